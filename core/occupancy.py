"""The agent's spatial memory: an allocentric top-down occupancy map built from depth (SPEC section 2).

Each depth frame is back-projected with the camera intrinsics, moved into the world by the (possibly
estimated) pose, and classified by height measured from the floor under the agent: points lower
than ``eta_h`` are *seen*, points between ``eta_l`` and ``eta_h`` are *obstacles*, seen cells that
hold no obstacle are *free*. Small holes are closed per frame with OpenCV morphology, the newest
frame wins per cell, and per-cell observation counts ``n_i`` are kept for smooth-coverage.
Egocentric crops (agent at the centre, heading up) are produced with one ``cv2.warpAffine`` per
crop; pixels that fall outside the map are UNKNOWN. Everything per frame is vectorised: the
per-pixel camera rays are cached per :class:`~core.types.CameraSpec`, rasterisation works on a
small window around the frame's points, and no Python loop runs over pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from core.errors import ConfigError
from core.types import CameraSpec, Pose

UNKNOWN = 0
FREE = 1
OCCUPIED = 2


@dataclass(frozen=True)
class MapProfile:
    """Map parameters of one dataset profile (SPEC section 2 table)."""

    name: str
    cell_size: float  # metres per cell (s)
    eta_l: float  # obstacle band lower height, metres above the floor
    eta_h: float  # obstacle band upper height; points above it are not "seen"
    s_fine: float  # fine egocentric crop side, metres
    s_coarse: float  # coarse egocentric crop side, metres
    extent_m: float  # side of the square allocentric map, centred on the start pose
    max_depth: float = 3.0  # depth readings beyond this are ignored for mapping
    free_close_px: int = 3  # closing kernel on the per-frame free mask
    obstacle_close_px: int = 3  # closing kernel on the per-frame obstacle mask

    @classmethod
    def avd_like(cls) -> "MapProfile":
        return cls(name="avd-like", cell_size=0.05, eta_l=0.3, eta_h=1.8, s_fine=3.0, s_coarse=10.0,
                   extent_m=40.0, obstacle_close_px=3)

    @classmethod
    def mp3d_like(cls) -> "MapProfile":
        return cls(name="mp3d-like", cell_size=0.1, eta_l=0.5, eta_h=2.0, s_fine=4.0, s_coarse=20.0,
                   extent_m=80.0, obstacle_close_px=5)

    @classmethod
    def named(cls, name: str) -> "MapProfile":
        """The profile called ``avd-like`` or ``mp3d-like``."""
        if name == "avd-like":
            return cls.avd_like()
        if name == "mp3d-like":
            return cls.mp3d_like()
        raise ConfigError(f"unknown map profile {name!r}: expected 'avd-like' or 'mp3d-like'")


@dataclass(frozen=True)
class FrameUpdate:
    """What one ``update`` saw: the cells of this frame and their counts n_i after the increment."""

    cells: np.ndarray  # (N, 2) int rows, cols
    counts: np.ndarray  # (N,) int32


@lru_cache(maxsize=16)
def _camera_rays(camera: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel (left, up) offsets per metre of z-depth, flattened: point = depth * (1, left, up)."""
    fx, fy, cx, cy = camera.intrinsics()
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    left = -(u - cx) / fx
    up = -(v - cy) / fy
    return left.ravel(), up.ravel()


@lru_cache(maxsize=8)
def _kernel(size: int) -> np.ndarray:
    return np.ones((size, size), np.uint8)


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

    def __eq__(self, other: object) -> bool:
        # By content, so two maps built from the same frames compare equal (gymnasium's env
        # checker compares info dicts of identically seeded runs).
        if not isinstance(other, OccupancyMap):
            return NotImplemented
        return (self.profile == other.profile and self.origin == other.origin
                and np.array_equal(self.grid, other.grid) and np.array_equal(self.counts, other.counts))

    __hash__ = None  # mutable

    # ------------------------------------------------------------------ coordinates

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        return (int(math.floor((y - self.origin[1]) / self.cell_size)),
                int(math.floor((x - self.origin[0]) / self.cell_size)))

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        return (self.origin[0] + (col + 0.5) * self.cell_size, self.origin[1] + (row + 0.5) * self.cell_size)

    @property
    def seen_area(self) -> float:
        """Area of the cells that are not UNKNOWN, in m^2."""
        return self._known_cells * self.cell_size**2

    # ------------------------------------------------------------------ fusion

    def points_from_depth(self, *, depth: np.ndarray, pose: Pose,
                          camera: CameraSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World x, y and height-above-the-agent's-floor of every valid depth pixel (0 < d <= max)."""
        d = np.asarray(depth, dtype=np.float32).reshape(-1)
        if d.size != camera.width * camera.height:
            raise ConfigError(f"OccupancyMap.update: depth has {d.size} pixels but the camera is "
                              f"{camera.width}x{camera.height}")
        left_k, up_k = _camera_rays(camera)
        valid = (d > 0.0) & (d <= self.profile.max_depth)
        dv = d[valid].astype(np.float64)
        fwd = dv
        left = dv * left_k[valid]
        height = camera.height_m + dv * up_k[valid]  # camera sits height_m above the floor under it
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        x = pose.x + c * fwd - s * left
        y = pose.y + s * fwd + c * left
        return x, y, height

    def update(self, *, depth: np.ndarray, pose: Pose, camera: CameraSpec) -> FrameUpdate:
        """Fuse one depth frame seen from ``pose``; returns this frame's cells and their counts."""
        x, y, h = self.points_from_depth(depth=depth, pose=pose, camera=camera)
        p = self.profile
        seen = h < p.eta_h
        x, y, h = x[seen], y[seen], h[seen]
        empty = FrameUpdate(cells=np.zeros((0, 2), np.int64), counts=np.zeros(0, np.int32))
        if x.size == 0:
            return empty
        cols = np.floor((x - self.origin[0]) / self.cell_size).astype(np.int64)
        rows = np.floor((y - self.origin[1]) / self.cell_size).astype(np.int64)
        inside = (rows >= 0) & (rows < self.shape[0]) & (cols >= 0) & (cols < self.shape[1])
        if not inside.all():
            rows, cols, h = rows[inside], cols[inside], h[inside]
            if rows.size == 0:
                return empty
        obstacle = h > p.eta_l
        # Rasterise on a window around this frame's points (padded for the closing kernels) so the
        # per-frame cost does not depend on the map size.
        pad = max(p.free_close_px, p.obstacle_close_px)
        r0 = max(int(rows.min()) - pad, 0)
        c0 = max(int(cols.min()) - pad, 0)
        r1 = min(int(rows.max()) + pad + 1, self.shape[0])
        c1 = min(int(cols.max()) + pad + 1, self.shape[1])
        wh, ww = r1 - r0, c1 - c0
        flat = (rows - r0) * ww + (cols - c0)
        seen_win = np.bincount(flat, minlength=wh * ww).reshape(wh, ww) > 0
        obst_win = np.bincount(flat[obstacle], minlength=wh * ww).reshape(wh, ww) > 0
        free_win = (seen_win & ~obst_win).astype(np.uint8)
        obst_u8 = obst_win.astype(np.uint8)
        if p.free_close_px > 1:
            free_win = cv2.morphologyEx(free_win, cv2.MORPH_CLOSE, _kernel(p.free_close_px))
        if p.obstacle_close_px > 1:
            obst_u8 = cv2.morphologyEx(obst_u8, cv2.MORPH_CLOSE, _kernel(p.obstacle_close_px))
        obst_mask = obst_u8.astype(bool)
        frame = free_win.astype(bool) | obst_mask
        # Newest frame wins: this frame's labels overwrite whatever the cell held before.
        labels = np.where(obst_mask, OCCUPIED, FREE).astype(np.uint8)
        view = self.grid[r0:r1, c0:c1]
        self._known_cells += int(np.count_nonzero(frame & (view == UNKNOWN)))
        view[frame] = labels[frame]
        cview = self.counts[r0:r1, c0:c1]
        cview[frame] += 1
        fr, fc = np.nonzero(frame)
        cells = np.stack([fr + r0, fc + c0], axis=1)
        return FrameUpdate(cells=cells, counts=cview[fr, fc].copy())

    # ------------------------------------------------------------------ crops

    def egocentric_crop(self, *, pose: Pose, size_m: float, out_px: int) -> np.ndarray:
        """(out_px, out_px) uint8 crop of ``grid`` centred on ``pose``, heading towards row 0.

        Column index grows to the agent's right. Pixels outside the map are UNKNOWN.
        """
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
        m = np.array([[a, b, e], [f, g, t]], dtype=np.float64)
        return cv2.warpAffine(self.grid, m, (out_px, out_px), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=UNKNOWN)

    def egocentric_channels(self, *, pose: Pose, size_m: float, out_px: int) -> np.ndarray:
        """The crop as the env's (P, P, 2) uint8: channel 0 occupied, channel 1 explored (0/255)."""
        crop = self.egocentric_crop(pose=pose, size_m=size_m, out_px=out_px)
        out = np.empty((out_px, out_px, 2), np.uint8)
        out[..., 0] = (crop == OCCUPIED) * np.uint8(255)
        out[..., 1] = (crop != UNKNOWN) * np.uint8(255)
        return out
