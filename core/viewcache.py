"""Per-view caches for backends whose views are fixed (``has_views``: a graph of pre-rendered
views): what a view contributes to the map and which landmarks it sees depend on the view alone
(and the map's placement), so they are computed on the first visit and reused after.

Used by :class:`~core.env.ExplorationEnv` only where that holds exactly: the backend declares
``has_views`` and the env applies no noise model (the depth is the view's stored frame and the
pose is the view's pose). The cached path gives bit-identical maps (tests compare it with the
uncached one); the env clears the caches when the scene changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from core.occupancy import FrameCells, OccupancyMap
from core.types import CameraSpec, Pose


class ViewFrameCache:
    """A bounded map from (view, map origin, map shape) to that view's closed frame, kept as
    its labelled cells (:class:`~core.occupancy.FrameCells`: fusing them visits only those cells).

    The map is placed around the episode's start pose, so a view's windows are shared by the
    episodes that start at the same place, and always within an episode. Oldest entries go
    first once ``max_entries`` are kept (an 84x84 frame's cells take 5 bytes each, a few kB).
    """

    def __init__(self, *, max_entries: int = 4096) -> None:
        self.max_entries = max_entries
        self._windows: dict[tuple, FrameCells | None] = {}
        self.hits = self.misses = 0

    def update(self, *, occupancy: OccupancyMap, view: tuple[int, int], depth: np.ndarray, pose: Pose,
               camera: CameraSpec) -> Any:  # fmt: skip
        """``occupancy.update(depth=, pose=, camera=)``, with the frame's windows from the cache."""
        key = (view, occupancy.origin, occupancy.shape)
        windows = self._windows.get(key, _MISSING)
        if windows is _MISSING:
            self.misses += 1
            windows = occupancy.frame_cells(occupancy.frame_windows(depth=depth, pose=pose, camera=camera))
            if len(self._windows) >= self.max_entries:
                del self._windows[next(iter(self._windows))]
            self._windows[key] = windows
        else:
            self.hits += 1
        return occupancy.fuse_cells(windows)

    def clear(self) -> None:
        self._windows.clear()


_MISSING: Any = object()


class ViewCropCache:
    """The egocentric map channels of each (view, crop size), kept while no label change of the
    map touches the cells the crop reads (its footprint, :meth:`OccupancyMap.crop_footprint`).

    A graph scene's view has one pose, so its crop changes only when the map's labels under it
    do; most steps of an episode change no label at all (a revisited view rewrites the labels
    it wrote before). The caller reports every fusion's ``changed_box`` to :meth:`invalidate`
    and clears the cache with every new map. Returned crops are fresh copies.
    """

    def __init__(self, *, max_entries: int = 8192) -> None:
        self.max_entries = max_entries
        self._slot: dict[tuple, int] = {}
        self._crops: list[np.ndarray] = []
        self._footprints = np.zeros((max_entries, 4), np.int64)
        self._valid = np.zeros(max_entries, bool)
        self.hits = self.misses = 0

    def channels(self, *, occupancy: OccupancyMap, view: tuple[int, int], pose: Pose, size_m: float,
                 out_px: int) -> np.ndarray:  # fmt: skip
        """``occupancy.egocentric_channels(pose=, size_m=, out_px=)``, from the cache while valid."""
        key = (view, size_m, out_px)
        i = self._slot.get(key)
        if i is not None and self._valid[i]:
            self.hits += 1
            return self._crops[i].copy()
        self.misses += 1
        crop = occupancy.egocentric_channels(pose=pose, size_m=size_m, out_px=out_px)
        if i is None:
            if len(self._crops) >= self.max_entries:
                self.clear()
            i = self._slot[key] = len(self._crops)
            self._crops.append(crop.copy())
            self._footprints[i] = occupancy.crop_footprint(pose=pose, size_m=size_m, out_px=out_px)
        else:
            self._crops[i] = crop.copy()
        self._valid[i] = True
        return crop

    def invalidate(self, box: tuple[int, int, int, int] | None) -> None:
        """Forget the crops whose footprint meets ``box`` (row0, col0, row1, col1); None: nothing changed."""
        if box is None or not self._crops:
            return
        n = len(self._crops)
        fp = self._footprints[:n]
        r0, c0, r1, c1 = box
        self._valid[:n] &= (fp[:, 0] >= r1) | (fp[:, 2] <= r0) | (fp[:, 1] >= c1) | (fp[:, 3] <= c0)

    def clear(self) -> None:
        self._slot.clear()
        self._crops.clear()
        self._valid[:] = False


class ViewResultCache:
    """Results of a per-view test (e.g. which landmarks a view sees), keyed by view; unbounded:
    a scene has a fixed, finite set of views."""

    def __init__(self) -> None:
        self._results: dict[tuple[int, int], Any] = {}

    def get(self, view: tuple[int, int], compute: Any) -> Any:
        result = self._results.get(view, _MISSING)
        if result is _MISSING:
            result = self._results[view] = compute()
        return result

    def clear(self) -> None:
        self._results.clear()
