"""Difficult PointNav goals, found automatically (paper Appendix, "Generating difficult testing
episodes for PointNav").

The paper asks "how difficult would it be for an agent that has not explored the environment to
reach the target?": such an agent assumes all unknown space is free, heads for the goal, and
pays for every obstacle it discovers on the way by turning back and re-planning. The authors
picked such start/goal pairs by hand; here the question is answered by simulating that agent
on the scene's true navigability (:func:`naive_path_length`): it plans A* on "everything not yet
seen blocked is free", walks the plan, and sees the blocked cells in line of sight within the
map's depth range (3 m) all around it, re-planning whenever its plan runs into one. A goal is
*difficult* when this agent's SPL, geodesic / its path length, is at most ``max_naive_spl``: it
would be misled. Goals are drawn per (scene, start cell) from a generator seeded by the scene id
and the start alone, so every method and seed meets the same goals; they are cached in a JSON
file per scene (``GoalCache``) and reused. When a start has fewer difficult goals than asked,
the least easy of the others fill the list, flagged ``difficult: false``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from core.navgrid import NavGrid
from core.planning import astar

# A straight line this close to the geodesic is (nearly) free: the naive agent walks it.
_STRAIGHT_RATIO = 1.1


@dataclass(frozen=True)
class DifficultyCriterion:
    """When a start/goal pair counts as difficult, and where goals are drawn from."""

    max_naive_spl: float = 0.8  # difficult: the unexplored agent's SPL is at most this
    sensor_range_m: float = 3.0  # what the unexplored agent sees around it (the map's depth limit)
    min_geodesic_m: float = 2.0  # goals nearer than this are not PointNav episodes
    max_geodesic_m: float = 30.0  # and goals farther than T_nav allows are left out
    candidates: int = 48  # goals drawn per start and tested
    min_separation_m: float = 1.0  # goals of one start at least this far apart


@dataclass(frozen=True)
class PointNavGoal:
    """One PointNav episode's goal for a given start, with what the criterion found."""

    x: float
    y: float
    geodesic_m: float
    naive_length_m: float  # inf when the unexplored agent never arrives
    naive_spl: float
    difficult: bool

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["naive_length_m"] = None if not math.isfinite(self.naive_length_m) else self.naive_length_m
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PointNavGoal:
        length = d["naive_length_m"]
        return cls(x=float(d["x"]), y=float(d["y"]), geodesic_m=float(d["geodesic_m"]),
                   naive_length_m=math.inf if length is None else float(length), naive_spl=float(d["naive_spl"]),
                   difficult=bool(d["difficult"]))  # fmt: skip


# --------------------------------------------------------------------------- the unexplored agent


@lru_cache(maxsize=8)
def _ray_offsets(range_cells: float) -> tuple[np.ndarray, np.ndarray]:
    """(rays, samples) row/col offsets of rays all around, half a cell apart, ``range_cells`` long;
    enough rays that neighbouring rays are under a cell apart at the far end."""
    n_rays = max(16, int(math.ceil(2 * math.pi * range_cells)))
    angles = np.linspace(0.0, 2 * math.pi, n_rays, endpoint=False)
    t = np.arange(1, int(math.ceil(2 * range_cells)) + 1) * 0.5
    dr = np.floor(0.5 + np.sin(angles)[:, None] * t[None, :]).astype(np.int64)
    dc = np.floor(0.5 + np.cos(angles)[:, None] * t[None, :]).astype(np.int64)
    return dr, dc


class _Eyes:
    """Line-of-sight looks on one grid: the grid padded by the range (outside = blocked), so a
    look is one ``take`` of flat offsets and an ``argmax`` per ray, with no bounds tests."""

    def __init__(self, free: np.ndarray, range_cells: float) -> None:
        dr, dc = _ray_offsets(range_cells)
        self.pad = int(max(np.abs(dr).max(), np.abs(dc).max())) + 1
        self.blocked = np.pad(~free, self.pad, constant_values=True)
        self.width = self.blocked.shape[1]
        self.offsets = dr * self.width + dc  # (rays, samples) flat offsets
        self.shape = free.shape

    def look(self, known_blocked: np.ndarray, cell: tuple[int, int]) -> None:
        """Mark the first blocked cell along every ray from ``cell`` (the map edge counts as blocked)."""
        base = (cell[0] + self.pad) * self.width + cell[1] + self.pad
        hits = self.blocked.take(base + self.offsets)
        seen = hits.any(axis=1)
        flat = (base + self.offsets)[seen, hits.argmax(axis=1)[seen]]
        r, c = flat // self.width - self.pad, flat % self.width - self.pad
        ok = (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])
        known_blocked[r[ok], c[ok]] = True


def naive_path_length(*, navgrid: NavGrid, start: tuple[float, float], goal: tuple[float, float],
                      sensor_range_m: float = 3.0, max_length_m: float = 200.0) -> float:  # fmt: skip
    """Metres walked from ``start`` to ``goal`` by an agent that assumes unknown space is free.

    It plans A* (8-connected) on "not seen blocked", walks the plan cell by cell, looks around
    every ``sensor_range_m / 10`` of walking (blocked cells in line of sight within range), and
    re-plans when a seen blocked cell lies on the rest of its plan (or when it bumps into one).
    Returns inf if it finds no path or walks more than ``max_length_m``.
    """
    free = navgrid.traversable
    s = navgrid.cell_size
    here, target = navgrid.world_to_cell(*start), _free_cell_near(navgrid, *goal)
    if not navgrid.in_bounds(*here) or target is None:
        return math.inf
    eyes = _Eyes(free, sensor_range_m / s)
    known = np.zeros(free.shape, bool)
    look_every = max(1.0, 0.1 * sensor_range_m / s)  # cells walked between looks
    eyes.look(known, here)
    walked = 0.0
    since_look = 0.0
    for _ in range(10_000):
        if here == target:
            return walked * s
        path = astar(traversable=~known, start=here, goal=target)
        if path is None:
            return math.inf
        for k in range(1, len(path)):
            nxt = (int(path[k, 0]), int(path[k, 1]))
            if not free[nxt]:  # bumped into what it had not seen (hidden behind a corner)
                known[nxt] = True
                break
            step = math.hypot(nxt[0] - here[0], nxt[1] - here[1])
            walked += step
            since_look += step
            here = nxt
            if walked * s > max_length_m:
                return math.inf
            if since_look >= look_every:
                since_look = 0.0
                eyes.look(known, here)
                rest = path[k + 1 :]
                if len(rest) and known[rest[:, 0], rest[:, 1]].any():
                    break  # the plan runs into something just seen: re-plan
    return math.inf


def _free_cell_near(navgrid: NavGrid, x: float, y: float) -> tuple[int, int] | None:
    """The traversable cell of (x, y), or the nearest traversable one of its 3x3 neighbourhood (a
    graph node may sit on a cell the grid's inflation marks blocked); None if there is none."""
    r, c = navgrid.world_to_cell(x, y)
    h, w = navgrid.shape
    best, best_d = None, math.inf
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w and navgrid.traversable[rr, cc] and dr * dr + dc * dc < best_d:
                best, best_d = (rr, cc), dr * dr + dc * dc
    return best


def classify(*, navgrid: NavGrid, start: tuple[float, float], goal: tuple[float, float],
             criterion: DifficultyCriterion = DifficultyCriterion()) -> PointNavGoal:  # fmt: skip
    """The goal with its geodesic, the unexplored agent's path and SPL, and whether it is difficult."""
    cell = _free_cell_near(navgrid, *goal)
    geodesic = math.inf if cell is None else float(navgrid.geodesic_from(*start)[cell])
    if not math.isfinite(geodesic):
        return PointNavGoal(goal[0], goal[1], math.inf, math.inf, 0.0, False)
    straight = math.hypot(goal[0] - start[0], goal[1] - start[1])
    if geodesic <= _STRAIGHT_RATIO * straight:  # the straight line is (nearly) free: not misled
        return PointNavGoal(goal[0], goal[1], geodesic, geodesic, 1.0, False)
    length = naive_path_length(navgrid=navgrid, start=start, goal=goal, sensor_range_m=criterion.sensor_range_m,
                               max_length_m=max(4 * geodesic, 20.0))  # fmt: skip
    spl = 0.0 if not math.isfinite(length) else min(1.0, geodesic / max(length, geodesic, 1e-9))
    return PointNavGoal(goal[0], goal[1], geodesic, length, spl, spl <= criterion.max_naive_spl)


def _stable_seed(*parts: object) -> int:
    digest = hashlib.blake2b("\x1f".join(str(p) for p in parts).encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") & 0x7FFFFFFF


def find_goals(*, navgrid: NavGrid, scene_id: str, start: tuple[float, float], count: int,
               criterion: DifficultyCriterion = DifficultyCriterion(),
               standable: Callable[[float, float], tuple[float, float]] | None = None) -> list[PointNavGoal]:  # fmt: skip
    """``count`` goals for a start: the difficult ones first (hardest first), then, if too few are
    difficult, the least easy of the others; goals at least ``min_separation_m`` apart.
    ``standable(x, y)`` moves a candidate to where the agent can stand (a graph backend's node).
    Deterministic in (scene id, start cell, grid)."""
    cell = navgrid.world_to_cell(*start)
    geo = navgrid.geodesic_from(*start)
    ok = np.isfinite(geo) & (geo >= criterion.min_geodesic_m) & (geo <= criterion.max_geodesic_m)
    cells = np.argwhere(ok)
    if len(cells) == 0:
        return []
    rng = np.random.default_rng(_stable_seed("pointnav-goals", scene_id, cell[0], cell[1]))
    picked = cells[rng.choice(len(cells), size=min(criterion.candidates, len(cells)), replace=False)]
    points = [navgrid.cell_to_world(int(r), int(c)) for r, c in picked]
    if standable is not None:
        points = list(dict.fromkeys(standable(x, y) for x, y in points))  # snapped; duplicates dropped
    goals = [classify(navgrid=navgrid, start=start, goal=p, criterion=criterion) for p in points]
    goals = [g for g in goals if criterion.min_geodesic_m <= g.geodesic_m <= criterion.max_geodesic_m]
    order = sorted(range(len(goals)), key=lambda i: (not goals[i].difficult, goals[i].naive_spl, i))
    chosen: list[PointNavGoal] = []
    for i in order:  # greedy: skip goals next to one already chosen (one episode, not four copies)
        g = goals[i]
        if all(math.hypot(g.x - o.x, g.y - o.y) >= criterion.min_separation_m for o in chosen):
            chosen.append(g)
        if len(chosen) == count:
            break
    return chosen


# --------------------------------------------------------------------------- cache


def default_cache_dir() -> Path:
    root = os.environ.get("EXPLORE_CACHE_DIR")
    return (Path(root) if root else Path.home() / ".cache" / "explore-bench") / "pointnav"


class GoalCache:
    """Goals per (scene, start cell), one JSON file per scene and grid (atomic writes).

    The file name carries a digest of the grid and the criterion, so a rebuilt scene or another
    criterion never reads stale goals. Concurrent writers may each add starts; a lost update is
    only recomputed (goals are deterministic), never wrong.
    """

    def __init__(self, *, directory: Path | None) -> None:
        self.directory = Path(directory) if directory is not None else None
        self._memory: dict[tuple[str, str], dict[str, list[dict[str, Any]]]] = {}

    @staticmethod
    def _digest(navgrid: NavGrid, criterion: DifficultyCriterion, count: int) -> str:
        h = hashlib.blake2b(digest_size=8)
        h.update(np.packbits(navgrid.traversable).tobytes())
        h.update(json.dumps([navgrid.shape, navgrid.origin, navgrid.cell_size, asdict(criterion), count]).encode())
        return h.hexdigest()

    def path(self, *, scene_id: str, navgrid: NavGrid, criterion: DifficultyCriterion, count: int) -> Path | None:
        if self.directory is None:
            return None
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", scene_id).strip("_")[-80:]
        return self.directory / f"{safe}-{self._digest(navgrid, criterion, count)}.json"

    def goals(self, *, scene_id: str, navgrid: NavGrid, start: tuple[float, float], count: int,
              criterion: DifficultyCriterion,
              standable: Callable[[float, float], tuple[float, float]] | None = None) -> list[PointNavGoal]:  # fmt: skip
        from core.results import atomic_write_text

        path = self.path(scene_id=scene_id, navgrid=navgrid, criterion=criterion, count=count)
        key = (scene_id, str(path) if path is not None else self._digest(navgrid, criterion, count))
        entries = self._memory.get(key)
        if entries is None:
            entries = {}
            if path is not None and path.exists():
                try:
                    entries = json.loads(path.read_text(encoding="utf-8")).get("starts", {})
                except (json.JSONDecodeError, AttributeError):
                    entries = {}  # a damaged cache is recomputed, never trusted
            self._memory[key] = entries
        cell = navgrid.world_to_cell(*start)
        start_key = f"{cell[0]},{cell[1]}"
        if start_key not in entries:
            found = find_goals(navgrid=navgrid, scene_id=scene_id, start=start, count=count, criterion=criterion,
                               standable=standable)  # fmt: skip
            entries[start_key] = [g.to_json() for g in found]
            if path is not None:
                payload = {"scene_id": scene_id, "criterion": asdict(criterion), "count": count, "starts": entries}
                atomic_write_text(path=path, text=json.dumps(payload, indent=1, sort_keys=True))
        return [PointNavGoal.from_json(d) for d in entries[start_key]]
