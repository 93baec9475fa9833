"""The agent's spatial memory: an allocentric top-down occupancy map built from depth (paper Section 2.3).

Each depth frame is back-projected with the camera intrinsics, moved into the world by the (possibly
estimated) pose, and classified by height measured from the floor under the agent: points lower
than ``eta_h`` are *seen*, points between ``eta_l`` and ``eta_h`` are *obstacles*, seen cells that
hold no obstacle are *free*. Small holes are closed per frame with OpenCV morphology, the newest
frame wins per cell, and per-cell observation counts ``n_i`` are kept for smooth-coverage.
Egocentric crops (agent at the centre, heading up) are produced with one ``cv2.warpAffine`` per
crop; pixels that fall outside the map are UNKNOWN. No Python loop runs over pixels: the
per-pixel camera rays are cached per :class:`~core.types.CameraSpec`, the projection and the
fusion run as two compiled passes (:mod:`core._mapkernels`, numba), and rasterisation works on
a small window around the frame's points, so a frame's cost does not depend on the map size.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import cv2
import numpy as np

from core._mapkernels import fuse_cells, fuse_window, lookup_pairs, project_frame, window_cells
from core.errors import ConfigError
from core.profiles import MapProfile
from core.types import CameraSpec, Pose

UNKNOWN = 0
FREE = 1
OCCUPIED = 2


class FrameUpdate:
    """What one ``update`` saw: the cells of this frame and their counts n_i after the increment.

    ``counts`` is computed with the update; ``cells`` ((N, 2) int rows, cols, in the same order)
    on first access, since most consumers (the coverage rewards) read only the counts. The cells
    come from window rows/cols and the window's origin, or (``flat``, ``ncols``) from flat
    indices into the map.
    """

    __slots__ = ("counts", "_rows", "_cols", "_origin", "_cells", "_flat", "_ncols")

    def __init__(
        self,
        *,
        counts: np.ndarray,
        rows: np.ndarray | None = None,
        cols: np.ndarray | None = None,
        origin: tuple[int, int] = (0, 0),
        flat: np.ndarray | None = None,
        ncols: int = 0,
    ):
        self.counts = counts
        self._rows, self._cols, self._origin = rows, cols, origin
        self._flat, self._ncols = flat, ncols
        self._cells: np.ndarray | None = None

    @property
    def cells(self) -> np.ndarray:
        if self._cells is None:
            if self._flat is not None:
                flat = self._flat.astype(np.intp)
                self._cells = np.stack([flat // self._ncols, flat % self._ncols], axis=1)
            else:
                if self._rows is None or self._cols is None:
                    raise ValueError("FrameUpdate needs rows and cols, or flat indices")
                self._cells = np.stack([self._rows + self._origin[0], self._cols + self._origin[1]], axis=1)
        return self._cells

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FrameUpdate):
            return NotImplemented
        return np.array_equal(self.counts, other.counts) and np.array_equal(self.cells, other.cells)

    __hash__ = None  # type: ignore[assignment]  # holds arrays

    def __repr__(self) -> str:
        return f"FrameUpdate({len(self.counts)} cells)"


# grid label -> the env's two map channels (occupied, explored), 0/255; one lookup per crop
_CHANNELS_LUT = np.zeros((256, 2), np.uint8)
_CHANNELS_LUT[OCCUPIED, 0] = 255
_CHANNELS_LUT[[FREE, OCCUPIED], 1] = 255
_CHANNELS_PAIRS = _CHANNELS_LUT.view(np.uint16).reshape(256).copy()  # both channels of a label as one uint16


@lru_cache(maxsize=16)
def _camera_rays(camera: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel (left, up) offsets per metre of z-depth, flattened: point = depth * (1, left, up)."""
    fx, fy, cx, cy = camera.intrinsics()
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    left = -(u - cx) / fx
    up = -(v - cy) / fy
    return left.ravel().astype(np.float32), up.ravel().astype(np.float32)


@lru_cache(maxsize=16)
def _depth_limits(camera: CameraSpec, max_depth: float, eta_h: float) -> np.ndarray:
    """Per-pixel depth bound folding "valid (d <= max_depth)" and "seen (height < eta_h)" into one
    comparison: a ray pointing up by ``up`` per metre reaches eta_h at d = (eta_h - h_cam) / up."""
    _, up = _camera_rays(camera)
    with np.errstate(divide="ignore"):
        reach_eta = np.where(up > 0, (eta_h - camera.height_m) / up, np.inf)
    # Nudged up so that d == max_depth stays valid under the strict comparison.
    return np.minimum(np.float32(np.nextafter(np.float32(max_depth), np.float32(np.inf))), reach_eta).astype(np.float32)


@lru_cache(maxsize=8)
def _kernel(size: int) -> np.ndarray:
    return np.ones((size, size), np.uint8)


def _empty_update() -> FrameUpdate:
    empty = np.zeros(0, np.intp)
    return FrameUpdate(counts=np.zeros(0, np.int32), rows=empty, cols=empty)


class FrameWindows(NamedTuple):
    """One frame's closed label windows (0/1 free, 0/2 obstacle) and their top-left map cell."""

    free: np.ndarray
    obstacle: np.ndarray
    row0: int
    col0: int


class FrameCells(NamedTuple):
    """One frame's labelled cells as flat indices (ascending, int32) into a map of ``shape`` and
    their labels (1 free, 2 obstacle): :class:`FrameWindows` without the unlabelled cells, the
    compact form a per-view cache keeps (5 bytes a cell) and fuses fastest."""

    flat: np.ndarray
    labels: np.ndarray
    shape: tuple[int, int]
    box: tuple[int, int, int, int]  # the windows' (row0, col0, row1, col1) in the map


class _CameraTables:
    """Per-pixel constants of one camera under one map profile, flattened (hot-path lookups)."""

    def __init__(self, camera: CameraSpec, profile: MapProfile) -> None:
        self.camera = camera
        self.pixels = camera.width * camera.height
        self.left, self.up = _camera_rays(camera)
        self.limit = _depth_limits(camera, profile.max_depth, profile.eta_h)
        # a point is an obstacle when its height above the camera, d * up, exceeds this
        self.band = np.float32(profile.eta_l - camera.height_m)


class MapSnapshot(NamedTuple):
    """An :class:`OccupancyMap` as ``env.info`` carries it: plain data (arrays, tuples, numbers,
    the frozen :class:`MapProfile`), compared field by field, never a live map object.

    ``known`` is a read-only copy of the map's labels (``UNKNOWN``/``FREE``/``OCCUPIED``) over
    ``box`` = (row0, col0, row1, col1), the bounding box of every cell a frame has written (rows
    row0..row1-1); every cell outside it is UNKNOWN. Copying the box, not the whole map, keeps
    the per-step cost small (a few kB; gymnasium requires each step's info to share no array
    with an earlier one). ``grid`` builds the full (H, W) label grid from it.
    """

    known: np.ndarray
    box: tuple[int, int, int, int]
    shape: tuple[int, int]
    origin: tuple[float, float]
    cell_size: float
    profile: MapProfile

    @property
    def grid(self) -> np.ndarray:
        """The full (H, W) uint8 label grid (a new array on every access: O(H W))."""
        grid = np.zeros(self.shape, np.uint8)
        r0, c0, r1, c1 = self.box
        grid[r0:r1, c0:c1] = self.known
        return grid

    @property
    def seen_area(self) -> float:
        """Area of the cells that are not UNKNOWN, in m^2."""
        return float(np.count_nonzero(self.known)) * self.cell_size**2

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        return (
            int(math.floor((y - self.origin[1]) / self.cell_size)),
            int(math.floor((x - self.origin[0]) / self.cell_size)),
        )

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        return (self.origin[0] + (col + 0.5) * self.cell_size, self.origin[1] + (row + 0.5) * self.cell_size)


class OccupancyMap:
    """An allocentric {unknown, free, occupied} grid with per-cell observation counts."""

    def __init__(self, *, profile: MapProfile, center: tuple[float, float] = (0.0, 0.0)) -> None:
        self.profile = profile
        self.cell_size = profile.cell_size
        n = int(math.ceil(profile.extent_m / profile.cell_size))
        self.shape = (n, n)
        self.origin = (center[0] - n * self.cell_size / 2.0, center[1] - n * self.cell_size / 2.0)
        self.grid = np.zeros(self.shape, np.uint8)
        self.counts = np.zeros(self.shape, np.int32)
        self._known_cells = 0
        self._camera_tables: _CameraTables | None = None
        # Bounding box (row0, col0, row1, col1) of the cells written by fuse_windows; empty at first.
        self._box = (n, n, 0, 0)
        # (row0, col0, row1, col1) bounding the cells whose label the last fusion changed, None
        # when it changed none (per-view crop caches keep crops that no change touched).
        self.changed_box: tuple[int, int, int, int] | None = None

    def snapshot(self) -> MapSnapshot:
        """The map's labels now, as plain data for ``env.info`` (:class:`MapSnapshot`): a copy of
        the bounding box of the cells written so far (cells set on ``grid`` directly, not through
        :meth:`update`, are not tracked)."""
        r0, c0, r1, c1 = self._box
        if r1 <= r0:
            r0 = c0 = r1 = c1 = 0
        known = self.grid[r0:r1, c0:c1].copy()
        known.flags.writeable = False
        return MapSnapshot(known, (r0, c0, r1, c1), self.shape, self.origin, self.cell_size, self.profile)

    def copy(self) -> OccupancyMap:
        """An independent copy (grid and counts copied; camera tables shared, read-only)."""
        other = OccupancyMap.__new__(OccupancyMap)
        other.__dict__.update(self.__dict__)
        other.grid = self.grid.copy()
        other.counts = self.counts.copy()
        return other

    # ------------------------------------------------------------------ coordinates

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        return (
            int(math.floor((y - self.origin[1]) / self.cell_size)),
            int(math.floor((x - self.origin[0]) / self.cell_size)),
        )

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        return (self.origin[0] + (col + 0.5) * self.cell_size, self.origin[1] + (row + 0.5) * self.cell_size)

    @property
    def seen_area(self) -> float:
        """Area of the cells that are not UNKNOWN, in m^2."""
        return self._known_cells * self.cell_size**2

    # ------------------------------------------------------------------ fusion

    def points_from_depth(
        self, *, depth: np.ndarray, pose: Pose, camera: CameraSpec
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World x, y and height-above-the-agent's-floor of every valid depth pixel (0 < d <= max)."""
        d = np.asarray(depth, dtype=np.float32).reshape(-1)
        left_k, up_k = _camera_rays(camera)
        valid = np.flatnonzero((d > 0.0) & (d <= self.profile.max_depth))
        x, y = self._to_world(d[valid], left_k[valid], pose)
        return x, y, camera.height_m + d[valid] * up_k[valid]

    @staticmethod
    def _to_world(d: np.ndarray, left_k: np.ndarray, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        # Camera frame: forward = d, left = d * left_k; rotate by the heading, translate by the pose.
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        x = d * (np.float32(c) - np.float32(s) * left_k)
        y = d * (np.float32(s) + np.float32(c) * left_k)
        return x + np.float32(pose.x), y + np.float32(pose.y)

    def _tables(self, camera: CameraSpec) -> _CameraTables:
        tables = self._camera_tables
        if tables is None or (tables.camera is not camera and tables.camera != camera):
            tables = self._camera_tables = _CameraTables(camera, self.profile)
        return tables

    def update(self, *, depth: np.ndarray, pose: Pose, camera: CameraSpec) -> FrameUpdate:
        """Fuse one depth frame seen from ``pose``; returns this frame's cells and their counts."""
        return self.fuse_windows(self.frame_windows(depth=depth, pose=pose, camera=camera))

    def frame_windows(self, *, depth: np.ndarray, pose: Pose, camera: CameraSpec) -> FrameWindows | None:
        """What one frame contributes, before fusion: its closed free and obstacle windows and
        where they lie in this map (None: no point of the frame is seen). A function of the
        depth, the pose and the map's origin and shape only, so a caller that sees the same
        frame from the same pose again (a graph backend's fixed views) may keep and reuse it."""
        p = self.profile
        tables = self._tables(camera)
        d = np.asarray(depth, dtype=np.float32).reshape(-1)
        if d.size != tables.pixels:
            raise ConfigError(
                f"OccupancyMap.update: depth has {d.size} pixels but the camera is {camera.width}x{camera.height}"
            )
        inv = 1.0 / self.cell_size
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        reach = (p.max_depth * math.sqrt(2.0) + 1.0) * inv  # no point lies further from the camera
        pc, pr = (pose.x - self.origin[0]) * inv, (pose.y - self.origin[1]) * inv
        near_edge = not (reach <= pc < self.shape[1] - reach and reach <= pr < self.shape[0] - reach)
        # One pass over the pixels: "valid (0 < d <= max_depth) and seen (height < eta_h)" as one
        # per-pixel bound, the cell col = d * (c - s*left_k) / cell + (x - origin_x) / cell (and
        # the row likewise) in float32, the obstacle test, and the label window around the
        # frame's cells (padded for the closing kernels, so the per-frame cost does not depend
        # on the map size): 1 seen, 2 where any obstacle point falls.
        f32 = np.float32
        free_win, obst_win, r0, c0, n = project_frame(
            d,
            tables.limit,
            tables.left,
            tables.up,
            tables.band,
            f32(-s * inv),
            f32(c * inv),
            f32(pc),
            f32(c * inv),
            f32(s * inv),
            f32(pr),
            self.shape[0],
            self.shape[1],
            near_edge,
            max(p.free_close_px, p.obstacle_close_px),
        )
        if n == 0:
            return None
        # Closing (max then min filters) keeps the values 0/1 and 0/2; the frame's label is
        # max(closed free, closed obstacle).
        if p.free_close_px > 1:
            free_win = cv2.morphologyEx(free_win, cv2.MORPH_CLOSE, _kernel(p.free_close_px))
        if p.obstacle_close_px > 1:
            obst_win = cv2.morphologyEx(obst_win, cv2.MORPH_CLOSE, _kernel(p.obstacle_close_px))
        return FrameWindows(free_win, obst_win, r0, c0)

    def fuse_windows(self, windows: FrameWindows | None) -> FrameUpdate:
        """Write a frame's windows (from :meth:`frame_windows`, of this map or one with the same
        origin and shape) into the map; returns the frame's cells and their counts."""
        if windows is None:
            self.changed_box = None
            return _empty_update()
        free_win, obst_win, r0, c0 = windows
        wh, ww = free_win.shape
        # Newest frame wins: this frame's labels overwrite whatever the cells held before.
        known, rows, cols, counts = fuse_window(
            free_win, obst_win, self.grid[r0 : r0 + wh, c0 : c0 + ww], self.counts[r0 : r0 + wh, c0 : c0 + ww]
        )
        self._known_cells += int(known)
        b = self._box
        self._box = (min(b[0], r0), min(b[1], c0), max(b[2], r0 + wh), max(b[3], c0 + ww))
        self.changed_box = (r0, c0, r0 + wh, c0 + ww)  # conservatively: the whole window
        return FrameUpdate(counts=counts, rows=rows, cols=cols, origin=(r0, c0))

    def frame_cells(self, windows: FrameWindows | None) -> FrameCells | None:
        """The labelled cells of a frame's windows (from :meth:`frame_windows` of this map), in
        the row-major order :meth:`fuse_windows` visits them."""
        if windows is None:
            return None
        free_win, obst_win, r0, c0 = windows
        flat, labels = window_cells(free_win, obst_win, r0, c0, self.shape[1])
        flat.flags.writeable = labels.flags.writeable = False
        return FrameCells(flat, labels, self.shape, (r0, c0, r0 + free_win.shape[0], c0 + free_win.shape[1]))

    def fuse_cells(self, cells: FrameCells | None) -> FrameUpdate:
        """:meth:`fuse_windows` for a frame kept as :class:`FrameCells` (of a map with the same
        origin and shape): the same cells written in the same order, bit-identical."""
        if cells is None:
            self.changed_box = None
            return _empty_update()
        if not (self.grid.flags.c_contiguous and self.counts.flags.c_contiguous):  # raveling must not copy
            self.grid, self.counts = np.ascontiguousarray(self.grid), np.ascontiguousarray(self.counts)
        ncols = self.shape[1]
        known, counts, r0, c0, r1, c1 = fuse_cells(
            cells.flat, cells.labels, self.grid.reshape(-1), self.counts.reshape(-1), ncols
        )
        self._known_cells += int(known)
        self.changed_box = (r0, c0, r1, c1) if r1 else None
        b, w = self._box, cells.box
        self._box = (min(b[0], w[0]), min(b[1], w[1]), max(b[2], w[2]), max(b[3], w[3]))
        return FrameUpdate(counts=counts, flat=cells.flat, ncols=ncols)

    # ------------------------------------------------------------------ crops

    def _crop_matrix(self, pose: Pose, size_m: float, out_px: int) -> list[list[float]]:
        """The inverse affine map of :meth:`egocentric_crop`: output pixel (row i, col j) samples
        the map cell (row f*j + g*i + t, col a*j + b*i + e), rounded by OpenCV."""
        k = size_m / out_px  # metres per output pixel
        c = (out_px - 1) / 2.0
        ch, sh = math.cos(pose.heading), math.sin(pose.heading)
        s = self.cell_size
        # Output pixel (i, j): forward = (c - i) k, right = (j - c) k; the agent's right is
        # (sin h, -cos h). Solve for the source (col, row) whose cell centre is that world point.
        # src_col = a*j + b*i + e ; src_row = f*j + g*i + t
        a, b = k * sh / s, -k * ch / s
        f, g = -k * ch / s, -k * sh / s
        e = (pose.x - self.origin[0]) / s - 0.5 - a * c - b * c
        t = (pose.y - self.origin[1]) / s - 0.5 - f * c - g * c
        return [[a, b, e], [f, g, t]]

    def crop_footprint(self, *, pose: Pose, size_m: float, out_px: int) -> tuple[int, int, int, int]:
        """(row0, col0, row1, col1) bounding every map cell :meth:`egocentric_crop` can read for
        this pose and size, with a 2-cell margin for OpenCV's rounding (it may reach past the map)."""
        (a, b, e), (f, g, t) = self._crop_matrix(pose, size_m, out_px)
        last = out_px - 1
        corners = [(0, 0), (0, last), (last, 0), (last, last)]
        cols = [a * j + b * i + e for i, j in corners]
        rows = [f * j + g * i + t for i, j in corners]
        return (
            math.floor(min(rows)) - 2,
            math.floor(min(cols)) - 2,
            math.ceil(max(rows)) + 3,
            math.ceil(max(cols)) + 3,
        )

    def egocentric_crop(self, *, pose: Pose, size_m: float, out_px: int) -> np.ndarray:
        """(out_px, out_px) uint8 crop of ``grid`` centred on ``pose``, heading towards row 0.

        Column index grows to the agent's right. Pixels outside the map are UNKNOWN.
        """
        m = np.array(self._crop_matrix(pose, size_m, out_px), dtype=np.float64)
        return cv2.warpAffine(
            self.grid,
            m,
            (out_px, out_px),
            flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=UNKNOWN,
        )

    def egocentric_channels(self, *, pose: Pose, size_m: float, out_px: int) -> np.ndarray:
        """The crop as the env's (P, P, 2) uint8: channel 0 occupied, channel 1 explored (0/255)."""
        crop = self.egocentric_crop(pose=pose, size_m=size_m, out_px=out_px)
        # = _CHANNELS_LUT.take(crop, axis=0), one compiled pass (tests/core/test_occupancy.py)
        return lookup_pairs(crop, _CHANNELS_PAIRS).view(np.uint8).reshape(out_px, out_px, 2)
