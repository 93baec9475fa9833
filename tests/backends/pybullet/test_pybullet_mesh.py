"""Mesh scans: round trip of a procedural house through .glb, axes, scale, sidecars and bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from backends.pybullet.backend import PyBulletBackend
from backends.pybullet.export import export_layout
from backends.pybullet.mesh import ARRAY_PATH_MAX_VERTICES
from core.errors import SceneLoadError
from core.types import CameraSpec, MotionSpec, Pose

CAM = CameraSpec(width=48, height=48)
MOTION = MotionSpec()


@pytest.fixture(scope="module")
def procedural():
    backend = PyBulletBackend(camera=CAM, motion=MOTION)
    backend.load(scene_id="procedural-small/test-002")
    yield backend
    backend.close()


@pytest.fixture(scope="module")
def exported(procedural, tmp_path_factory):
    folder = tmp_path_factory.mktemp("scan")
    return export_layout(procedural.layout, path=folder / "house.glb")


def _resampled(grid, onto):
    """``grid.traversable`` sampled at the cell centres of ``onto``."""
    rows, cols = np.mgrid[0 : onto.shape[0], 0 : onto.shape[1]]
    xs = onto.origin[0] + (cols + 0.5) * onto.cell_size
    ys = onto.origin[1] + (rows + 0.5) * onto.cell_size
    r = np.floor((ys - grid.origin[1]) / grid.cell_size).astype(int)
    c = np.floor((xs - grid.origin[0]) / grid.cell_size).astype(int)
    ok = (r >= 0) & (r < grid.shape[0]) & (c >= 0) & (c < grid.shape[1])
    out = np.zeros(onto.shape, bool)
    out[ok] = grid.traversable[r[ok], c[ok]]
    return out


def test_glb_round_trip_keeps_navigability_depth_and_objects(procedural, exported):
    scan = PyBulletBackend(camera=CAM, motion=MOTION)
    scan.load(scene_id=f"mesh:{exported}")
    g0, g1 = procedural.navigability(), scan.navigability()
    assert g1.floor_z == pytest.approx(0.0, abs=0.02)
    a0, a1 = g0.traversable.sum(), g1.traversable.sum()
    assert abs(a1 - a0) / a0 < 0.05, (a0, a1)
    both = _resampled(g1, onto=g0)
    iou = (both & g0.traversable).sum() / (both | g0.traversable).sum()
    assert iou > 0.9, iou
    # the same views in both scenes (the exported glb is y-up; the loader turned it back)
    for seed in range(3):
        obs = scan.reset(seed=seed)
        ref = procedural.render(pose=scan.true_pose())
        assert np.mean(np.abs(obs.depth - ref.depth) < 0.02) >= 0.99
        # instance ids come from the sidecar boxes cutting the scan into per-object bodies
        assert np.mean(obs.semantic == ref.semantic) >= 0.98
    objs, ref_objs = scan.objects(), procedural.objects()
    assert [o.instance_id for o in objs] == [o.instance_id for o in ref_objs]
    for a, b in zip(objs, ref_objs):
        assert a.category == b.category
        assert np.allclose(a.center, b.center, atol=1e-6) and np.allclose(a.size, b.size, atol=1e-6)
    # motion works against the concave collision mesh: walk until blocked, stay navigable
    scan.reset(seed=4)
    for _ in range(60):
        scan.move(action=0)
        pose = scan.true_pose()
        assert g1.is_traversable(pose.x, pose.y)
    scan.close()


def test_up_axis_and_scale_options(procedural, tmp_path):
    path = export_layout(procedural.layout, path=tmp_path / "house.ply")  # z-up, like ExploreBench
    extents = []
    for scale in (1.0, 2.0):
        backend = PyBulletBackend(camera=CAM, motion=MOTION, mesh_scale=scale)
        backend.load(scene_id=f"mesh:{path}")
        extents.append(np.array(backend.navigability().shape) * 0.05 - 1.0)  # minus the 0.5 m margins
        if scale == 1.0:
            assert (
                abs(backend.navigability().traversable.sum() - procedural.navigability().traversable.sum())
                < 0.05 * procedural.navigability().traversable.sum()
            )
        backend.close()
    assert np.allclose(extents[1], 2.0 * extents[0], atol=0.1), extents
    # a z-up file read as y-up would stand on its side (its height its y extent): refused at load,
    # naming the option to set (it used to load, with a floor on a wall face)
    wrong = PyBulletBackend(camera=CAM, motion=MOTION, mesh_up_axis="y")
    with pytest.raises(SceneLoadError, match="the up axis is probably wrong .* set mesh_up_axis: z"):
        wrong.load(scene_id=f"mesh:{path}")
    wrong.close()


@pytest.mark.slow  # 11 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_large_mesh_goes_through_a_written_obj(tmp_path):
    floor = trimesh.creation.box(extents=[8, 8, 0.1])
    floor.apply_translation([4, 4, -0.05])
    grid = trimesh.creation.icosphere(subdivisions=6, radius=0.5)  # 40962 vertices
    grid.apply_translation([4, 6, 0.5])
    assert len(grid.vertices) > ARRAY_PATH_MAX_VERTICES
    wall = trimesh.creation.box(extents=[8, 0.1, 2.5])  # a scan rises above the camera (plausibility check)
    wall.apply_translation([4, 8.05, 1.25])
    path = tmp_path / "big.obj"
    trimesh.util.concatenate([floor, grid, wall]).export(path)
    backend = PyBulletBackend(camera=CAM, motion=MOTION)
    backend.load(scene_id=f"mesh:{path}")
    obs = backend.reset(pose=Pose(4.0, 3.0, np.pi / 2))
    assert not backend.navigability().is_traversable(4.0, 6.0)
    assert backend.navigability().is_traversable(4.0, 3.0)
    assert (obs.depth > 0).mean() > 0.3
    backend.close()


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "file not found"),
        (b"", "file is empty"),
        (b"glTF\x02\x00\x00\x00garbage-not-a-real-glb", "could not be read"),
    ],
)
def test_missing_empty_and_corrupt_files(tmp_path, content, match):
    path = tmp_path / "scan.glb"
    if content is not None:
        path.write_bytes(content)
    backend = PyBulletBackend(camera=CAM, motion=MOTION)
    with pytest.raises(SceneLoadError, match=match) as err:
        backend.load(scene_id=f"mesh:{path}")
    assert str(path) in str(err.value)
    backend.close()


def test_unsupported_suffix_relative_path_and_no_floor(tmp_path):
    backend = PyBulletBackend(camera=CAM, motion=MOTION)
    with pytest.raises(SceneLoadError, match="unsupported file type"):
        backend.load(scene_id=f"mesh:{tmp_path / 'scan.fbx'}")
    with pytest.raises(SceneLoadError, match="absolute path"):
        backend.load(scene_id="mesh:relative/scan.glb")
    pole = trimesh.creation.cylinder(radius=0.05, height=2.0)  # no large horizontal surface
    pole.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))  # lying down
    path = tmp_path / "pole.ply"
    pole.export(path)
    with pytest.raises(SceneLoadError, match="floor"):
        backend.load(scene_id=f"mesh:{path}")
    backend.close()


@pytest.mark.parametrize(
    "records, match",
    [
        ("{not json", "not valid JSON"),
        ({"a": 1}, "expected a JSON list"),
        ([{"instance_id": 1, "category": "chair", "center": [0, 0, 0]}], r"\[0\] is missing key 'size'"),
        ([{"instance_id": 0, "category": "chair", "center": [0, 0, 0], "size": [1, 1, 1]}], r"\[0\]\.instance_id"),
        ([{"instance_id": 1, "category": "", "center": [0, 0, 0], "size": [1, 1, 1]}], r"\[0\]\.category"),
        (
            [{"instance_id": 1, "category": "bed", "center": [0, 0], "size": [1, 1, 1]}],
            r"\[0\]\.center must be 3 finite",
        ),
        (
            [{"instance_id": 1, "category": "bed", "center": [0, 0, 0], "size": [1, -1, 1]}],
            r"\[0\]\.size must be 3 positive",
        ),
        (
            [{"instance_id": 2, "category": "bed", "center": [0, 0, 0], "size": [1, 1, 1]}] * 2,
            r"\[1\]\.instance_id must be a unique",
        ),
    ],
)
def test_malformed_sidecar(tmp_path, records, match):
    box = trimesh.creation.box(extents=[4, 4, 0.1])
    wall = trimesh.creation.box(extents=[4, 0.1, 2.5])  # a scan rises above the camera (plausibility check)
    wall.apply_translation([0, 2.05, 1.25])
    path = tmp_path / "room.ply"
    trimesh.util.concatenate([box, wall]).export(path)
    sidecar = tmp_path / "room.objects.json"
    sidecar.write_text(records if isinstance(records, str) else json.dumps(records))
    backend = PyBulletBackend(camera=CAM, motion=MOTION)
    with pytest.raises(SceneLoadError, match=match) as err:
        backend.load(scene_id=f"mesh:{path}")
    assert str(sidecar) in str(err.value)
    backend.close()


@pytest.mark.parametrize("suffix", [".gltf", ".obj", ".ply"])
def test_box_room_scan_in_every_format(tmp_path, suffix):
    from backends.pybullet.procedural import box_room

    path = export_layout(box_room(width=4.0, depth=3.0), path=tmp_path / f"room{suffix}")
    backend = PyBulletBackend(camera=CAM, motion=MOTION)
    backend.load(scene_id=f"mesh:{path}")
    area = backend.navigability().reachable_area(2.0, 1.5)
    r = MOTION.agent_radius
    assert area == pytest.approx((4.0 - 2 * r) * (3.0 - 2 * r), rel=0.05)
    assert backend.objects() == []
    backend.close()
