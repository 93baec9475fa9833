"""Visitation metrics (paper Section 4.2): area, objects and landmarks visited during exploration.

Each metric reads the environment's ground-truth trackers from ``info`` (true pose, clean depth;
never the agent's noisy estimate) and reports a raw value plus a fraction of what the scene
offers:

* ``area-visited``: ``area_visited_m2`` = ``info['gt_seen_area']``. The paper normalises it by
  the best oracle's area on the same episode: set ``normalise: best-oracle`` in the experiment
  (core/protocol.py; the runner then adds ``area_visited_norm``). ``normaliser: reachable``
  adds a cheap geometric ``area_visited_fraction`` without rendering: the area reachable from
  the start, dilated by the agent radius plus ``wall_margin_m`` (it ignores what is seen across
  furniture, so it runs low; clipped to 1). The former ``sweep`` normaliser (an occupancy map
  fused from renders on a lattice) was removed: on graph scenes it rendered at poses the graph
  snaps elsewhere and saturated early, and on a large mesh it cost minutes per scene.
* ``objects-visited``: ``objects_visited`` = ``len(info['objects_visited'])`` and its fraction
  of ``context.objects`` (NaN when the scene has no annotated objects).
* ``landmarks-visited``: the same against ``context.landmarks``.

Metrics are updated after every step and read at the experiment's interval steps.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Annotated, Any, ClassVar

import cv2
import numpy as np

from core.errors import ConfigError
from core.interfaces import Metric
from core.options import Opt
from core.types import EpisodeContext, Pose, StepRecord

_INF = float("inf")
_NORMALISERS = ("none", "reachable")
# Per-process cache of scene normalisers (one per scene and reachable component).
_NORMALISER_CACHE: dict[tuple[Any, ...], float] = {}


def _reachable_mask(context: EpisodeContext, pose: Pose) -> np.ndarray:
    navgrid = context.navgrid
    mask = navgrid.reachable_from(pose.x, pose.y)
    if not mask.any():
        # The true pose can sit a hair outside the traversable grid after a collision; fall back
        # to every traversable cell rather than to a zero normaliser.
        mask = np.asarray(navgrid.traversable, dtype=bool)
    return mask


def reachable_visible_area(*, context: EpisodeContext, start: Pose, wall_margin_m: float) -> float:
    """Reachable area from ``start`` dilated by the agent radius + ``wall_margin_m``, in m^2."""
    navgrid = context.navgrid
    mask = _reachable_mask(context, start).astype(np.uint8)
    radius_cells = int(math.ceil((context.motion.agent_radius + wall_margin_m) / navgrid.cell_size))
    if radius_cells > 0:
        size = 2 * radius_cells + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        padded = cv2.copyMakeBorder(mask, radius_cells, radius_cells, radius_cells, radius_cells,
                                    cv2.BORDER_CONSTANT, value=0)  # fmt: skip
        mask = cv2.dilate(padded, kernel)
    return float(mask.sum()) * navgrid.cell_size**2


class AreaVisited(Metric):
    """Area seen (m^2, ground-truth map); optionally a fraction of the reachable area."""

    id = "area-visited"
    description = "m^2 of the scene seen (ground-truth map); normalise: best-oracle divides by the best oracle"
    value_range: ClassVar[dict[str, tuple[float, float]]] = {
        "area_visited_m2": (0.0, _INF),
        "area_visited_fraction": (0.0, 1.0),
    }
    higher_is_better: ClassVar[dict[str, bool]] = {"area_visited_m2": True, "area_visited_fraction": True}

    def __init__(
        self,
        *,
        normaliser: Annotated[
            str, Opt("none: m^2 only; reachable: also the fraction of the reachable floor", choices=_NORMALISERS)
        ] = "none",
        wall_margin_m: Annotated[
            float, Opt("floor this close to walls is not counted as reachable, metres", ge=0)
        ] = 0.3,
    ) -> None:
        if normaliser not in _NORMALISERS:
            raise ConfigError(
                f"metric 'area-visited': option normaliser: expected one of {', '.join(_NORMALISERS)}, "
                f"got {normaliser!r}"
            )
        if not wall_margin_m >= 0:
            raise ConfigError(f"metric 'area-visited': option wall_margin_m: expected >= 0, got {wall_margin_m}")
        self.normaliser = normaliser
        self.wall_margin_m = float(wall_margin_m)
        self._context: EpisodeContext | None = None
        self._area = 0.0
        self._visible: float | None = None

    def reset(self, *, context: EpisodeContext) -> None:
        self._context = context
        self._area = 0.0
        self._visible = None

    def _visible_area(self, start: Pose) -> float:
        context = self._context
        navgrid = context.navgrid
        component = _reachable_mask(context, start)
        # Key by the scene and by the reachable component's first cell: starts in the same
        # component share a normaliser, and the scene's set of components is small.
        first = int(np.flatnonzero(component)[0]) if component.any() else -1
        key = (context.episode.scene_id, context.motion.agent_radius, navgrid.shape, navgrid.cell_size, first,
               self.wall_margin_m)  # fmt: skip
        if key not in _NORMALISER_CACHE:
            _NORMALISER_CACHE[key] = reachable_visible_area(
                context=context, start=start, wall_margin_m=self.wall_margin_m
            )
        return _NORMALISER_CACHE[key]

    def update(self, *, step: StepRecord) -> None:
        if self._context is None:
            raise RuntimeError("area-visited: update() called before reset()")
        self._area = float(step.info["gt_seen_area"])
        if self._visible is None and self.normaliser == "reachable":
            self._visible = self._visible_area(step.info["true_pose"])

    def value(self) -> dict[str, float]:
        if self.normaliser == "none":
            return {"area_visited_m2": self._area}
        visible = self._visible or 0.0
        fraction = min(1.0, self._area / visible) if visible > 0 else 0.0
        return {"area_visited_m2": self._area, "area_visited_fraction": fraction}


class _CountVisited(Metric):
    """Shared logic: a set of ids visited so far (from ``info[_info_key]``) against a total."""

    _info_key: ClassVar[str]
    _name: ClassVar[str]

    def __init__(self) -> None:
        self._visited: frozenset = frozenset()
        self._total = 0

    @abstractmethod
    def _total_of(self, context: EpisodeContext) -> int:
        """How many objects / landmarks the scene has (the fraction's denominator)."""

    def reset(self, *, context: EpisodeContext) -> None:
        self._visited = frozenset()
        self._total = self._total_of(context)

    def update(self, *, step: StepRecord) -> None:
        # The env's tracker is cumulative already; the union guards against a tracker that
        # reports only this step's visits.
        self._visited = self._visited | frozenset(step.info[self._info_key])

    def value(self) -> dict[str, float]:
        count = float(len(self._visited))
        fraction = count / self._total if self._total else float("nan")
        return {self._name: count, f"{self._name}_fraction": fraction}


class ObjectsVisited(_CountVisited):
    """Objects visited (paper Section 4.2 rules, decided by the env's tracker): count and fraction."""

    id = "objects-visited"
    description = "number and fraction of the scene's annotated objects visited"
    _info_key = "objects_visited"
    _name = "objects_visited"
    value_range: ClassVar[dict[str, tuple[float, float]]] = {
        "objects_visited": (0.0, _INF),
        "objects_visited_fraction": (0.0, 1.0),
    }
    higher_is_better: ClassVar[dict[str, bool]] = {"objects_visited": True, "objects_visited_fraction": True}

    def _total_of(self, context: EpisodeContext) -> int:
        return len(context.objects)


class LandmarksVisited(_CountVisited):
    """Landmark views matched by the agent's pose (paper Section 4.2): count and fraction."""

    id = "landmarks-visited"
    description = "number and fraction of the scene's landmark views visited"
    needs_landmarks: ClassVar[bool] = True  # the runner asks the env to mine landmark views
    _info_key = "landmarks_visited"
    _name = "landmarks_visited"
    value_range: ClassVar[dict[str, tuple[float, float]]] = {
        "landmarks_visited": (0.0, _INF),
        "landmarks_visited_fraction": (0.0, 1.0),
    }
    higher_is_better: ClassVar[dict[str, bool]] = {"landmarks_visited": True, "landmarks_visited_fraction": True}

    def _total_of(self, context: EpisodeContext) -> int:
        return len(context.landmarks)
