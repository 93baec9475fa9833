"""The compiled map update (core._mapkernels) against a plain vectorised numpy statement of the
same rules (paper Section 2.3), bit for bit: random depth frames and poses, both profiles, frames
near and across the map's edge, empty and all-invalid frames."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from core.occupancy import OCCUPIED, MapProfile, OccupancyMap
from core.types import CameraSpec, Pose

CAM = CameraSpec()


def _reference_update(omap: OccupancyMap, depth: np.ndarray, pose: Pose, camera: CameraSpec):
    """The map update as numpy array operations on ``omap.grid``/``omap.counts``; returns the
    frame's (cells, counts) and the number of cells that became known."""
    p = omap.profile
    fx, fy, cx, cy = camera.intrinsics()
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    left = (-(u - cx) / fx).ravel().astype(np.float32)
    up = (-(v - cy) / fy).ravel().astype(np.float32)
    with np.errstate(divide="ignore"):
        reach_eta = np.where(up > 0, (p.eta_h - camera.height_m) / up, np.inf)
    limit = np.minimum(np.nextafter(np.float32(p.max_depth), np.float32(np.inf)), reach_eta).astype(np.float32)
    d = depth.astype(np.float32).ravel()
    keep = (d > 0) & (d < limit)
    d, lk, uk = d[keep], left[keep], up[keep]
    inv = 1.0 / omap.cell_size
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    fc = (lk * np.float32(-s * inv) + np.float32(c * inv)) * d + np.float32((pose.x - omap.origin[0]) * inv)
    fr = (lk * np.float32(c * inv) + np.float32(s * inv)) * d + np.float32((pose.y - omap.origin[1]) * inv)
    obstacle = d * uk > np.float32(p.eta_l - camera.height_m)
    inside = (fc >= 0) & (fc < omap.shape[1]) & (fr >= 0) & (fr < omap.shape[0])
    cols, rows, obstacle = fc[inside].astype(int), fr[inside].astype(int), obstacle[inside]
    if cols.size == 0:
        return np.zeros((0, 2), int), np.zeros(0, np.int32), 0
    seen = np.zeros(omap.shape, np.uint8)
    seen[rows, cols] = 1
    obst = np.zeros(omap.shape, np.uint8)
    obst[rows[obstacle], cols[obstacle]] = OCCUPIED
    free = ((seen == 1) & (obst == 0)).astype(np.uint8)
    free = cv2.morphologyEx(free, cv2.MORPH_CLOSE, np.ones((p.free_close_px,) * 2, np.uint8))
    obst = cv2.morphologyEx(obst, cv2.MORPH_CLOSE, np.ones((p.obstacle_close_px,) * 2, np.uint8))
    labels = np.maximum(free, obst)
    # The kernel closes a window padded around the points; closing the whole map gives the
    # same labels there, and outside it nothing (no points within reach of the kernel).
    mask = labels > 0
    newly_known = int(np.count_nonzero(mask & (omap.grid == 0)))
    omap.grid[mask] = labels[mask]
    omap.counts[mask] += 1
    r, cidx = np.nonzero(mask)
    return np.stack([r, cidx], 1), omap.counts[r, cidx], newly_known


def _frames(rng, n):
    for k in range(n):
        depth = rng.uniform(0.0, 4.0, (CAM.height, CAM.width)).astype(np.float32)
        depth[rng.random(depth.shape) < 0.1] = 0.0  # holes
        if k % 5 == 0:  # a wall: smooth depth, many pixels per cell
            depth[:] = np.float32(rng.uniform(0.3, 3.5))
        yield (
            depth,
            Pose(float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-math.pi, math.pi))),
        )


@pytest.mark.parametrize("profile", ["avd-like", "mp3d-like"])
@pytest.mark.parametrize("where", ["centre", "edge"])
def test_compiled_update_matches_numpy_reference(profile, where):
    prof = MapProfile.named(profile)
    # "edge": the map is centred so that the agent stands 1 m from its border and part of
    # every frame falls outside it
    centre = (0.0, 0.0) if where == "centre" else (prof.extent_m / 2 - 1.0, 0.0)
    fast = OccupancyMap(profile=prof, center=centre)
    ref = OccupancyMap(profile=prof, center=centre)
    rng = np.random.default_rng(7)
    for depth, pose in _frames(rng, 40):
        before = ref._known_cells
        frame = fast.update(depth=depth, pose=pose, camera=CAM)
        cells, counts, newly = _reference_update(ref, depth, pose, CAM)
        ref._known_cells = before + newly
        np.testing.assert_array_equal(frame.cells, cells)
        np.testing.assert_array_equal(frame.counts, counts)
    np.testing.assert_array_equal(fast.grid, ref.grid)
    np.testing.assert_array_equal(fast.counts, ref.counts)
    assert fast.seen_area == pytest.approx(ref._known_cells * prof.cell_size**2)
    assert fast.seen_area == pytest.approx(np.count_nonzero(ref.grid) * prof.cell_size**2)
    assert (fast.grid == OCCUPIED).any() and (fast.grid == 1).any()


def test_frames_with_nothing_to_map():
    omap = OccupancyMap(profile=MapProfile.mp3d_like())
    for depth in (np.zeros((84, 84), np.float32), np.full((84, 84), 9.0, np.float32)):
        frame = omap.update(depth=depth, pose=Pose(0.0, 0.0, 0.0), camera=CAM)
        assert frame.cells.shape == (0, 2) and frame.counts.size == 0
    assert omap.seen_area == 0.0 and not omap.grid.any()
    # a frame entirely outside the map
    far = OccupancyMap(profile=MapProfile.mp3d_like(), center=(100.0, 100.0))
    assert far.update(depth=np.full((84, 84), 2.0, np.float32), pose=Pose(0.0, 0.0, 0.0), camera=CAM).counts.size == 0


def test_kernels_compile_without_a_writable_cache(monkeypatch):
    """With no cache location (numba's locators all refuse), ``compiled`` warns and compiles
    in-process instead of failing at import."""
    import numba.core.caching as caching

    from core._mapkernels import compiled

    # every cache implementation numba has (their names vary between releases) finds no locator
    for impl in [getattr(caching, n) for n in dir(caching) if hasattr(getattr(caching, n), "_locator_classes")]:
        monkeypatch.setattr(impl, "_locator_classes", [])

    def add_one(x):
        return x + 1

    with pytest.warns(RuntimeWarning, match="no writable numba cache"):
        kernel = compiled(add_one)
    assert kernel(41) == 42


def test_patch_medians_match_numpy_median_bit_for_bit():
    """The objects tracker's compiled patch medians equal ``np.median(patch[patch > 0])`` per patch:
    odd and even counts (the float32 mean of the middle two), holes, NaN, patches cut by the edge."""
    from core._mapkernels import patch_medians

    rng = np.random.default_rng(7)
    for trial in range(200):
        image = rng.uniform(0.1, 10.0, (84, 84)).astype(np.float32)
        image[rng.random((84, 84)) < rng.uniform(0, 0.9)] = 0.0  # holes: even and odd valid counts
        image[rng.random((84, 84)) < 0.02] = np.nan
        vs = rng.integers(-1, 86, 12)
        us = rng.integers(-1, 86, 12)
        k = int(rng.integers(0, 4))
        got = patch_medians(image, vs, us, k)
        for v, u, g in zip(vs, us, got):
            patch = image[max(0, v - k) : max(0, v + k + 1), max(0, u - k) : max(0, u + k + 1)]
            valid = patch[patch > 0]
            want = float(np.median(valid)) if valid.size else 0.0
            assert g == want, (trial, v, u, k, g, want)


@pytest.mark.parametrize("profile", ["avd-like", "mp3d-like"])
def test_fusing_kept_cells_equals_fusing_windows(profile):
    """The per-view cache's compact form (FrameCells, fused by fuse_cells) writes the same map,
    counts, seen area and frame cells as fusing the windows, frame after frame, revisits included."""
    prof = MapProfile.named(profile)
    by_windows = OccupancyMap(profile=prof, center=(prof.extent_m / 2 - 1.0, 0.0))  # frames cross the edge
    by_cells = OccupancyMap(profile=prof, center=(prof.extent_m / 2 - 1.0, 0.0))
    frames = list(_frames(np.random.default_rng(11), 12))
    for depth, pose in frames + frames[::-1]:  # revisits: counts grow on cells already known
        windows = by_windows.frame_windows(depth=depth, pose=pose, camera=CAM)
        a = by_windows.fuse_windows(windows)
        b = by_cells.fuse_cells(by_cells.frame_cells(windows))
        np.testing.assert_array_equal(a.counts, b.counts)
        np.testing.assert_array_equal(a.cells, b.cells)
        assert a == b and by_windows.seen_area == by_cells.seen_area
    np.testing.assert_array_equal(by_windows.grid, by_cells.grid)
    np.testing.assert_array_equal(by_windows.counts, by_cells.counts)
    assert by_cells.counts.max() >= 2
    assert by_cells.fuse_cells(None).counts.size == 0
