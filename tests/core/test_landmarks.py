"""Landmark mining (paper, Appendix G): embed sampled views, K-means, keep the clusters of low
spatial variance; per-episode sets; scans without semantics (a synthetic AVD scene)."""

from __future__ import annotations

import numpy as np
import pytest

from core.landmarks import MinerSettings, episode_landmarks, mine_landmarks, select_clusters
from core.testing.room_backend import BoxRoomBackend
from core.types import CameraSpec, MotionSpec, Pose

CAM = CameraSpec(width=32, height=32)


def test_clusters_with_high_spatial_variance_are_dropped():
    rng = np.random.default_rng(0)
    tight = rng.normal([1.0, 1.0, 0.0], 0.2, size=(10, 3))  # one place: variance ~0.08 m^2
    spread = np.concatenate([rng.normal([-4.0, 0.0, 0.0], 0.2, size=(5, 3)),
                             rng.normal([4.0, 0.0, 0.0], 0.2, size=(5, 3))])  # fmt: skip
    medium = rng.normal([0.0, 3.0, 0.0], 0.5, size=(8, 3))
    lone = np.array([[7.0, 7.0, 0.0]])
    positions = np.concatenate([tight, spread, medium, lone])
    labels = np.repeat([3, 1, 2, 0], [10, 10, 8, 1])
    kept = select_clusters(positions=positions, labels=labels, max_variance_m2=1.0, min_size=2)
    assert [c for c, _ in kept] == [3, 2]  # lowest variance first; the two-place look is dropped
    assert kept[0][1] == pytest.approx(tight.var(axis=0).sum())
    assert all(v < 1.0 for _, v in kept)
    # A stricter threshold keeps only the tight cluster; the singleton never counts.
    assert [c for c, _ in select_clusters(positions=positions, labels=labels, max_variance_m2=0.3)] == [3]


def _tinted(**kw):
    tints = (
        (-0.8, 0.8, 1.0, 2.8, (40, 60, 230)),  # a blue corner that looks like nothing else
        (-3.0, -2.0, -3.0, 3.0, (230, 40, 40)),  # the same red at both ends of the room
        (2.0, 3.0, -3.0, 3.0, (230, 40, 40)),
    )
    return BoxRoomBackend(camera=CAM, motion=MotionSpec.mp3d_like(), half_x=3.0, half_y=3.0, tints=tints, **kw)


def test_views_that_look_unique_become_landmarks_and_repeated_looks_do_not():
    backend = _tinted()
    backend.load(scene_id="box/test-000")
    navgrid = backend.navigability()
    settings = MinerSettings(n_samples=160, n_clusters=8)
    views = mine_landmarks(backend=backend, navgrid=navgrid, scene_id="box/test-000", seed=0, settings=settings)
    blue = [v for v in views if -0.8 <= v.pose.x <= 0.8 and 1.0 <= v.pose.y <= 2.8]
    red = [v for v in views if abs(v.pose.x) >= 2.0]
    assert len(blue) >= 1 and red == []
    assert all(v.spread_m2 < settings.max_variance_m2 and v.focus_depth > 0 for v in views)
    assert list(views) == sorted(views, key=lambda v: v.spread_m2)
    calls = backend.render_calls
    again = mine_landmarks(backend=backend, navgrid=navgrid, scene_id="box/test-000", seed=0, settings=settings)
    assert again == views and backend.render_calls == calls  # cached per scene, seed and settings


def test_episode_set_is_the_landmarks_reachable_from_the_start():
    backend = _tinted(boxes=((9, (0.0, 0.0, 1.0), (0.3, 6.0, 2.0)),))  # a wall splits the room at x = 0
    backend.load(scene_id="box/test-000")
    navgrid = backend.navigability()
    views = mine_landmarks(backend=backend, navgrid=navgrid, scene_id="box/test-000", seed=0,
                           settings=MinerSettings(n_samples=160, n_clusters=8))  # fmt: skip
    west = episode_landmarks(landmarks=views, navgrid=navgrid, start=Pose(-1.5, 0.0, 0.0))
    east = episode_landmarks(landmarks=views, navgrid=navgrid, start=Pose(1.5, 0.0, 0.0))
    assert set(west) | set(east) == set(views) and not set(west) & set(east)
    assert all(v.pose.x < 0 for v in west) and all(v.pose.x > 0 for v in east)


def test_mining_works_on_an_avd_scan_without_semantics(tmp_path):
    from backends.graph.avd_synthetic import write_synthetic_avd_scene
    from backends.graph.backend import GraphBackend

    grid = [(x * 0.3, z * 0.3) for z in range(3) for x in range(8)]
    folder = write_synthetic_avd_scene(folder=tmp_path / "Home_001_1", nodes_xz=grid)
    backend = GraphBackend(camera=CameraSpec(width=32, height=18), cache_dir=str(tmp_path / "cache"), source_backend="")
    backend.load(scene_id=f"avd:{folder}")
    assert backend.render(pose=Pose(0.0, 0.0, 0.0)).semantic is None
    views = mine_landmarks(backend=backend, navgrid=backend.navigability(), scene_id=f"avd:{folder}", seed=0,
                           settings=MinerSettings(n_samples=160))  # fmt: skip
    assert len(views) >= 1
    exact = {(round(p.x, 6), round(p.y, 6), round(p.heading, 6)) for p in backend.candidate_views()}
    assert all((round(v.pose.x, 6), round(v.pose.y, 6), round(v.pose.heading, 6)) in exact for v in views)
    backend.close()


def test_shipped_embedding_loads_and_gives_unit_vectors():
    import torch

    from core.landmark_embedding import EMBEDDING_DIM, EMBEDDING_FILE, contrastive_loss, embed_views

    assert EMBEDDING_FILE.is_file() and EMBEDDING_FILE.stat().st_size < 400_000  # small, in the package
    views = np.random.default_rng(0).integers(0, 255, size=(5, 84, 84, 3), dtype=np.uint8)
    z = embed_views(views)
    assert z.shape == (5, EMBEDDING_DIM) and np.allclose(np.linalg.norm(z, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(z, embed_views(views))  # deterministic (eval mode)
    # The loss prefers matched pairs: a batch whose second views are its first views shuffled scores worse.
    a = torch.nn.functional.normalize(torch.randn(6, 8), dim=1)
    far = ~torch.eye(6, dtype=torch.bool)
    assert contrastive_loss(a=a, b=a, far=far) < contrastive_loss(a=a, b=a.roll(1, 0), far=far)
