"""Tests of core.occupancy against analytic geometry (the fake box-room backend)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from core.errors import ConfigError
from core.occupancy import FREE, OCCUPIED, UNKNOWN, MapProfile, OccupancyMap
from core.testing.room_backend import BoxRoomBackend
from core.types import CameraSpec, MotionSpec, OdometryDelta, Pose

CAM = CameraSpec()


def _turn_in_place(backend, omap, *, steps: int, start: Pose):
    pose = start
    for k in range(steps):
        pose = Pose(start.x, start.y, start.heading + k * 2 * math.pi / steps)
        obs = backend.render(pose=pose)
        omap.update(depth=obs.depth, pose=pose, camera=CAM)
    return [start.heading + k * 2 * math.pi / steps for k in range(steps)]


def _true_seen_cells(
    omap,
    *,
    half: float | None = None,
    headings,
    cam: CameraSpec,
    max_depth: float = 3.0,
    lo: tuple[float, float] | None = None,
    hi: tuple[float, float] | None = None,
    eye: tuple[float, float] = (0.0, 0.0),
):
    """Cells of omap's grid that hold a floor or wall point some frame's pinhole can see (<= 3 m).

    The room is ``[lo, hi]`` (or ``[-half, half]^2``); the camera stands at ``eye`` and turns
    through ``headings``. Pure geometry: no depth image is involved.
    """
    if half is not None:
        lo, hi = (-half, -half), (half, half)
    fx, fy, cx, cy = cam.intrinsics()
    z_min = cam.height_m * fy / ((cam.height - 1) / 2.0)  # nearest floor depth in the bottom row
    tan_max = ((cam.width - 1) / 2.0) / fx
    gx = np.arange(lo[0] + 0.005, hi[0], 0.01)
    gy = np.arange(lo[1] + 0.005, hi[1], 0.01)
    fxs, fys = np.meshgrid(gx, gy)
    floor = np.stack([fxs.ravel(), fys.ravel()], 1)
    walls = np.concatenate(
        [np.stack([np.full_like(gy, v), gy], 1) for v in (lo[0], hi[0])]
        + [np.stack([gx, np.full_like(gx, v)], 1) for v in (lo[1], hi[1])]
    )
    pts = np.concatenate([floor, walls])
    rel = pts - np.asarray(eye)
    r = np.hypot(rel[:, 0], rel[:, 1])
    az = np.arctan2(rel[:, 1], rel[:, 0])
    seen = np.zeros(len(pts), bool)
    is_floor = np.arange(len(pts)) < len(floor)
    for h in headings:
        phi = np.arctan2(np.sin(az - h), np.cos(az - h))
        z = r * np.cos(phi)
        ok = (np.abs(phi) < math.pi / 2) & (np.abs(np.tan(phi)) <= tan_max) & (z <= max_depth)
        ok &= ~is_floor | (z >= z_min)
        seen |= ok
    pts = pts[seen]
    cols = np.floor((pts[:, 0] - omap.origin[0]) / omap.cell_size).astype(int)
    rows = np.floor((pts[:, 1] - omap.origin[1]) / omap.cell_size).astype(int)
    return len(set(zip(rows.tolist(), cols.tolist())))


@pytest.mark.parametrize("profile", [MapProfile.avd_like(), MapProfile.mp3d_like()], ids=lambda p: p.name)
def test_full_turn_in_box_room_matches_analytic_area(profile):
    half = 1.975 if profile.cell_size == 0.05 else 1.95  # wall faces mid-cell: no rounding ties
    backend = BoxRoomBackend(camera=CAM, motion=MotionSpec(), half_x=half, half_y=half)
    omap = OccupancyMap(profile=profile, center=(0.0, 0.0))
    headings = _turn_in_place(backend, omap, steps=36, start=Pose(0.0, 0.0, 0.3))
    truth = _true_seen_cells(omap, half=half, headings=headings, cam=CAM) * profile.cell_size**2
    assert truth > 8.0  # sanity: most of the 16 m^2 room minus the blind disk under the camera
    assert abs(omap.seen_area - truth) / truth < 0.05, (omap.seen_area, truth)
    # The walls are obstacles, the floor is free, the blind disk under the camera stays unknown.
    r, c = omap.world_to_cell(half - 1e-3, 0.0)
    assert omap.grid[r, c] == OCCUPIED
    r, c = omap.world_to_cell(1.5, 0.2)
    assert omap.grid[r, c] == FREE
    r, c = omap.world_to_cell(0.0, 0.0)
    assert omap.grid[r, c] == UNKNOWN
    assert omap.seen_area == pytest.approx(np.count_nonzero(omap.grid) * profile.cell_size**2)


@pytest.mark.parametrize(
    "top, expected",
    [(0.4, FREE), (0.7, OCCUPIED)],  # mp3d-like eta_l = 0.5 m above the floor under the agent
)
def test_heights_are_measured_from_the_floor(top, expected):
    box = (7, (2.0, 0.0, top / 2), (0.6, 0.6, top))
    backend = BoxRoomBackend(camera=CAM, motion=MotionSpec(), half_x=4.0, half_y=4.0, boxes=(box,))
    omap = OccupancyMap(profile=MapProfile.mp3d_like())
    pose = Pose(0.0, 0.0, 0.0)
    omap.update(depth=backend.render(pose=pose).depth, pose=pose, camera=CAM)
    r, c = omap.world_to_cell(1.75, 0.0)  # the box's near face
    assert omap.grid[r, c] == expected
    r, c = omap.world_to_cell(1.5, 0.0)  # floor in front of it
    assert omap.grid[r, c] == FREE


def test_points_above_eta_h_are_not_seen():
    shelf = (3, (2.0, 0.0, 2.3), (0.6, 3.0, 0.2))  # floating 2.2-2.4 m, above eta_h = 2.0 m
    backend = BoxRoomBackend(camera=CAM, motion=MotionSpec(), half_x=8.0, half_y=8.0, ceiling=5.0, boxes=(shelf,))
    pose = Pose(0.0, 0.0, 0.0)
    depth = backend.render(pose=pose).depth
    omap = OccupancyMap(profile=MapProfile.mp3d_like())
    x, y, h = omap.points_from_depth(depth=depth, pose=pose, camera=CAM)
    assert h.min() == pytest.approx(0.0, abs=1e-6)  # the floor is at height 0
    omap.update(depth=depth, pose=pose, camera=CAM)
    assert not (omap.grid == OCCUPIED).any()


def test_counts_accumulate_and_frame_update_reports_them():
    backend = BoxRoomBackend(camera=CAM, motion=MotionSpec())
    omap = OccupancyMap(profile=MapProfile.mp3d_like())
    pose = Pose(0.0, 0.0, 0.0)
    depth = backend.render(pose=pose).depth
    first = omap.update(depth=depth, pose=pose, camera=CAM)
    assert len(first.cells) > 50 and (first.counts == 1).all()
    second = omap.update(depth=depth, pose=pose, camera=CAM)
    assert (second.counts == 2).all()
    np.testing.assert_array_equal(first.cells, second.cells)
    assert omap.counts.sum() == 2 * len(first.cells)
    assert (omap.counts[first.cells[:, 0], first.cells[:, 1]] == 2).all()


def test_newest_frame_wins():
    box = (5, (1.8, 0.0, 0.5), (0.4, 0.4, 1.0))
    with_box = BoxRoomBackend(camera=CAM, motion=MotionSpec(), boxes=(box,))
    without = BoxRoomBackend(camera=CAM, motion=MotionSpec())
    omap = OccupancyMap(profile=MapProfile.mp3d_like())
    pose = Pose(0.0, 0.0, 0.0)
    omap.update(depth=with_box.render(pose=pose).depth, pose=pose, camera=CAM)
    r, c = omap.world_to_cell(1.62, 0.0)
    assert omap.grid[r, c] == OCCUPIED
    area = omap.seen_area
    omap.update(depth=without.render(pose=pose).depth, pose=pose, camera=CAM)
    assert omap.grid[r, c] == FREE
    assert omap.seen_area >= area


def test_crop_outside_the_map_is_unknown():
    profile = dataclasses.replace(MapProfile.mp3d_like(), extent_m=4.0)
    omap = OccupancyMap(profile=profile, center=(0.0, 0.0))
    omap.grid[:] = FREE
    crop = omap.egocentric_crop(pose=Pose(2.0, 2.0, 0.0), size_m=4.0, out_px=40)
    # Agent at the map's corner: exactly one quadrant of the crop lies inside the map.
    frac_unknown = float((crop == UNKNOWN).mean())
    assert frac_unknown == pytest.approx(0.75, abs=0.03)
    assert set(np.unique(crop)) == {UNKNOWN, FREE}


@pytest.mark.parametrize("heading", [0.0, 0.7, math.pi / 2, -2.5])
def test_crop_is_heading_up_with_right_to_the_right(heading):
    omap = OccupancyMap(profile=MapProfile.mp3d_like(), center=(0.0, 0.0))
    pose = Pose(0.3, -0.2, heading)
    ahead = pose.compose(OdometryDelta(forward=1.0))
    right = pose.compose(OdometryDelta(left=-1.0))
    # 3x3 blocks: nearest sampling of a rotated grid may skip a lone cell.
    for p, label in ((ahead, OCCUPIED), (right, FREE)):
        r, c = omap.world_to_cell(p.x, p.y)
        omap.grid[r - 1 : r + 2, c - 1 : c + 2] = label
    crop = omap.egocentric_crop(pose=pose, size_m=4.0, out_px=40)  # 0.1 m per pixel
    rows, cols = np.nonzero(crop == OCCUPIED)
    assert len(rows) >= 1
    assert abs(rows.mean() - (19.5 - 10)) <= 1.5 and abs(cols.mean() - 19.5) <= 1.5
    rows, cols = np.nonzero(crop == FREE)
    assert abs(rows.mean() - 19.5) <= 1.5 and abs(cols.mean() - (19.5 + 10)) <= 1.5
    ch = omap.egocentric_channels(pose=pose, size_m=4.0, out_px=40)
    assert ch.dtype == np.uint8 and ch.shape == (40, 40, 2)
    assert set(np.unique(ch)) <= {0, 255}
    np.testing.assert_array_equal(ch[..., 0] == 255, crop == OCCUPIED)
    np.testing.assert_array_equal(ch[..., 1] == 255, crop != UNKNOWN)


def test_depth_beyond_the_map_cutoff_is_ignored():
    backend = BoxRoomBackend(camera=CAM, motion=MotionSpec(), half_x=6.0, half_y=6.0)
    omap = OccupancyMap(profile=MapProfile.mp3d_like())
    pose = Pose(0.0, 0.0, 0.0)
    omap.update(depth=backend.render(pose=pose).depth, pose=pose, camera=CAM)
    xs = np.nonzero(omap.grid.any(axis=0))[0]
    x_far = omap.cell_to_world(0, int(xs.max()))[0]
    assert x_far <= 3.0 + omap.cell_size
    assert not (omap.grid == OCCUPIED).any()  # the walls at 6 m are beyond 3 m


def test_bad_depth_shape_and_profile_name_raise():
    omap = OccupancyMap(profile=MapProfile.mp3d_like())
    with pytest.raises(ConfigError, match="84x84"):
        omap.update(depth=np.ones((10, 10), np.float32), pose=Pose(0, 0, 0), camera=CAM)
    with pytest.raises(ConfigError, match="mp3d-like"):
        MapProfile.named("mp3d")


def test_egocentric_channels_are_the_label_lookup_of_the_crop():
    """The map channels (one compiled lookup) equal the table lookup ``take(crop, axis=0)`` on
    random maps, poses and both crop sizes, every label value included."""
    from core.occupancy import _CHANNELS_LUT

    prof = MapProfile.avd_like()
    omap = OccupancyMap(profile=prof)
    rng = np.random.default_rng(5)
    omap.grid[:] = rng.integers(0, 3, omap.shape)
    omap.grid[:40, :40] = rng.integers(0, 256, (40, 40))  # labels the map never holds: still the table's
    for _ in range(20):
        pose = Pose(float(rng.uniform(-19, 0)), float(rng.uniform(-19, 0)), float(rng.uniform(-np.pi, np.pi)))
        for size_m, px in ((prof.s_fine, 84), (prof.s_coarse, 84), (prof.s_fine, 31)):
            channels = omap.egocentric_channels(pose=pose, size_m=size_m, out_px=px)
            want = _CHANNELS_LUT.take(omap.egocentric_crop(pose=pose, size_m=size_m, out_px=px), axis=0)
            assert channels.dtype == np.uint8 and channels.shape == (px, px, 2)
            np.testing.assert_array_equal(channels, want)


@pytest.mark.parametrize("profile", ["avd-like", "mp3d-like"])
def test_crop_reads_only_cells_in_its_footprint(profile):
    """What the per-view crop cache relies on: changing every cell outside a crop's footprint
    leaves the crop unchanged (random poses, both crop sizes, footprints past the map's edge)."""
    prof = MapProfile.named(profile)
    omap = OccupancyMap(profile=prof)
    rng = np.random.default_rng(9)
    half = prof.extent_m / 2
    for _ in range(25):
        pose = Pose(float(rng.uniform(-half, half)), float(rng.uniform(-half, half)), float(rng.uniform(-np.pi, np.pi)))
        for size_m in (prof.s_fine, prof.s_coarse):
            omap.grid[:] = rng.integers(0, 3, omap.shape)
            before = omap.egocentric_crop(pose=pose, size_m=size_m, out_px=84)
            r0, c0, r1, c1 = omap.crop_footprint(pose=pose, size_m=size_m, out_px=84)
            inside = omap.grid[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)].copy()
            omap.grid[:] = rng.integers(0, 3, omap.shape)
            omap.grid[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = inside
            np.testing.assert_array_equal(omap.egocentric_crop(pose=pose, size_m=size_m, out_px=84), before)
