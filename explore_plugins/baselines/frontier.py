"""Frontier-based exploration (paper appendix, Algorithm 2): ``frontier`` is the paper's agent
(:class:`FrontierPolicy`, frontiers of the egocentric coarse crop); ``frontier-plus``
(:class:`FrontierPlusPolicy`) is this project's stronger extension, described below and in
docs/method.md.

``frontier-plus``:

Frontiers are FREE cells of the agent's occupancy map that are 4-adjacent to UNKNOWN cells; they
are grouped with OpenCV contours and sorted by length; a target is a random point of one of the
three longest. The agent navigates there with A* on the processed map (core.planning), replanning
every step, and samples a new target once it is reached, once planning has failed more than
``n_fail`` times, or after ``t_max`` steps (20 for the avd-like profile, 200 for mp3d-like). A
failed plan yields a random action, as in the paper; a collision also counts as a failed plan
(after marking the cells ahead occupied), so the agent cannot push against an unmapped obstacle
for ``t_max`` steps. The policy reads only what a fair agent has:
``info['agent']['map']`` (built from the *estimated* pose), ``info['agent']['estimated_pose']`` and the collision bit.
(The published frontier agent crashed at construction; this one is constructed with plain
keyword options and is tested end to end on both backends.)
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import cv2
import numpy as np

from core import hookimpl
from core.errors import ConfigError
from core.interfaces import Policy
from core.occupancy import FREE, UNKNOWN
from core.options import Opt
from core.planning import GridFrame, MapNavigator
from core.types import Action, EpisodeContext, Pose


def _require(ok: bool, option: str, expected: str, value: Any, policy: str = "frontier-plus") -> None:
    if not ok:
        raise ConfigError(f"policy '{policy}': option {option!r} must be {expected}, got {value!r}")


_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)


def frontier_mask(grid: np.ndarray) -> np.ndarray:
    """FREE cells with an UNKNOWN 4-neighbour; cells outside the map do not count as unknown
    (the map edge is not a frontier: nothing beyond it can be explored)."""
    unknown = (grid == UNKNOWN).astype(np.uint8)
    touches_unknown = cv2.dilate(unknown, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return (grid == FREE) & (touches_unknown > 0)


def detect_frontiers(grid: np.ndarray, *, min_cells: int = 1, exclude: np.ndarray | None = None) -> list[np.ndarray]:
    """Frontiers of ``grid`` as (N, 2) int arrays of distinct rows/cols, longest first.

    Grouping follows the paper: ``cv2.findContours`` on the frontier mask (external contours,
    every boundary pixel kept); a frontier's length is its number of distinct cells. Cells where
    ``exclude`` is True are removed first (e.g. the ones the agent already stands on).
    """
    mask = frontier_mask(grid)
    if exclude is not None:
        mask &= ~exclude
    if not mask.any():
        return []
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    frontiers = []
    for contour in contours:
        cells = np.unique(contour.reshape(-1, 2)[:, ::-1], axis=0)  # OpenCV points are (x=col, y=row)
        if len(cells) >= min_cells:
            frontiers.append(cells.astype(np.int64))
    # Stable sort on length, ties broken by the first cell, so the order is deterministic.
    frontiers.sort(key=lambda f: (-len(f), int(f[0, 0]), int(f[0, 1])))
    return frontiers


class FrontierPlusPolicy(Policy):
    """``frontier-plus``: an extension of the paper's frontier agent (docs/method.md): frontiers
    of the whole allocentric map, cells in reach excluded, a trail that keeps the passages the
    agent came through open, a full turn before falling back to forward-action-plus when no
    frontier is left, and (optionally) only frontiers the planner can reach."""

    id = "frontier-plus"
    description = "Frontier exploration on the whole allocentric map with extra robustness heuristics (extension)."

    def __init__(
        self,
        *,
        n_fail: Annotated[int, Opt("failed plans (collisions) before a new target is drawn", ge=0)] = 2,
        t_max: Annotated[
            int | None,
            Opt(
                "steps before a new target is drawn (paper Appendix E: 20 AVD / 200 MP3D)",
                ge=1,
                profile="frontier_t_max",
            ),
        ] = None,
        top_k: Annotated[int, Opt("targets are drawn from the top_k longest frontiers", ge=1)] = 3,
        min_frontier_cells: Annotated[int, Opt("frontiers with fewer cells are map noise, dropped", ge=1)] = 3,
        close_px: Annotated[int, Opt("morphological closing of the map before planning, cells", ge=1)] = 3,
        lookahead_m: Annotated[
            float | None, Opt("path-following waypoint distance, metres (null: 2 forward steps)", gt=0)
        ] = None,
        reach_m: Annotated[
            float | None,
            Opt(
                "a target within this distance is reached (default: PointNav's success radius)",
                gt=0,
                profile="success_radius_m",
            ),
        ] = None,
        reachable_only: Annotated[
            bool, Opt("draw only frontier cells the planner can reach (not in the paper)")
        ] = False,
    ) -> None:
        """``t_max`` defaults by profile (avd-like 20, mp3d-like 200); ``reach_m`` (target reached)
        defaults to PointNav's success radius (avd-like 0.5 m, mp3d-like 0.25 m);
        ``min_frontier_cells`` drops specks of map noise.
        ``reachable_only`` (not in the paper, off by default) keeps only frontier cells in the
        agent's connected component of the processed map, so targets seen through gaps the
        planner cannot pass are never drawn."""
        for name, value, low in (
            ("n_fail", n_fail, 0),
            ("top_k", top_k, 1),
            ("min_frontier_cells", min_frontier_cells, 1),
            ("close_px", close_px, 1),
        ):
            _require(
                isinstance(value, int) and not isinstance(value, bool) and value >= low,
                name,
                f"an integer >= {low}",
                value,
            )
        _require(t_max is None or (isinstance(t_max, int) and t_max >= 1), "t_max", "a positive integer or null", t_max)
        for name, value in (("lookahead_m", lookahead_m), ("reach_m", reach_m)):
            _require(
                value is None or (isinstance(value, (int, float)) and value > 0),
                name,
                "a positive number or null",
                value,
            )
        _require(isinstance(reachable_only, bool), "reachable_only", "true or false", reachable_only)
        self.n_fail = n_fail
        self.t_max_option = t_max
        self.top_k = top_k
        self.min_frontier_cells = min_frontier_cells
        self.close_px = close_px
        self.lookahead_m = lookahead_m
        self.reach_m_option = reach_m
        self.reachable_only = reachable_only
        self._navigator: MapNavigator | None = None
        self._rng = np.random.default_rng(0)
        self._target: tuple[float, float] | None = None
        self._failures = 0
        self._time_spent = 0
        self.last_status = "idle"  # why the last action was chosen: for tests and debugging

    def reset(self, *, context: EpisodeContext, seed: int) -> None:
        self._motion = context.motion
        self.t_max = self.t_max_option if self.t_max_option is not None else context.profile.frontier_t_max
        # Reached: PointNav's success radius (paper Appendix A.3), 0.5 m on the discrete avd-like
        # graph (one hop away) and 0.25 m mp3d-like; a frontier point by a wall may have no node nearer.
        self.reach_m = self.reach_m_option if self.reach_m_option is not None else context.profile.success_radius_m
        self._navigator = MapNavigator(motion=context.motion, close_px=self.close_px, lookahead_m=self.lookahead_m)
        self._rng = np.random.default_rng(seed)
        self._target = None
        self._planned_goal: tuple[float, float] | None = None
        self._failures = 0
        self._time_spent = 0
        self._no_frontier_steps = 0
        self._spin = int(self._rng.choice([Action.TURN_LEFT, Action.TURN_RIGHT]))
        self.last_status = "idle"

    @property
    def target(self) -> tuple[float, float] | None:
        """The current frontier target in world (estimated-frame) coordinates."""
        return self._target

    # ------------------------------------------------------------------ target sampling

    def _sample_target(self, *, grid: np.ndarray, frame: GridFrame, pose: Pose) -> tuple[float, float] | None:
        # Frontier cells already within reach would be "reached" at once: leave them out.
        exclude = np.zeros(grid.shape, bool)
        cell = frame.to_cell(pose.x, pose.y)
        radius = int(math.ceil(self.reach_m / frame.cell_size))
        r0, c0 = max(cell[0] - radius, 0), max(cell[1] - radius, 0)
        exclude[r0 : cell[0] + radius + 1, c0 : cell[1] + radius + 1] = True
        if self.reachable_only:
            exclude |= ~self._navigator.reachable(grid=grid, frame=frame, pose=pose)
        frontiers = detect_frontiers(grid, min_cells=self.min_frontier_cells, exclude=exclude)
        if not frontiers:
            return None
        chosen = frontiers[int(self._rng.integers(min(self.top_k, len(frontiers))))]
        r, c = chosen[int(self._rng.integers(len(chosen)))]
        x, y = frame.to_world(np.array([[r, c]]))[0]
        return float(x), float(y)

    def _fallback_action(self, *, collided: bool) -> int:
        """No frontier (none seen yet, e.g. facing a wall at the start, or none left): first a
        full turn on the spot in one seeded direction, which reveals frontiers if there are any;
        after that forward, turning the same way after a collision (forward-action-plus)."""
        self._no_frontier_steps += 1
        per_revolution = int(math.ceil(360.0 / self._motion.turn_deg))
        if self._no_frontier_steps <= per_revolution or collided:
            return self._spin
        return int(Action.MOVE_FORWARD)

    # ------------------------------------------------------------------ acting

    def act(self, *, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        if self._navigator is None:
            raise RuntimeError(f"{type(self).__name__}.act() called before reset()")
        occupancy = info["agent"]["map"]  # a fair policy: only the agent part of info
        pose: Pose = info["agent"]["estimated_pose"]
        grid = occupancy.grid
        frame = GridFrame.of(occupancy)
        collided = bool(int(np.asarray(observation.get("collision", 0))))
        if collided:
            self._navigator.notify_collision(frame=frame, pose=pose)
            # A plan that ran into something failed: counting it bounds how long the agent can
            # push against an obstacle the map does not show (e.g. lower than eta_l).
            self._failures += 1

        # Reached: near the target, or near the reachable cell the planner snapped it to (a
        # frontier point by a wall or under furniture may be closer to nothing the agent can get to).
        reached = any(
            p is not None and math.hypot(p[0] - pose.x, p[1] - pose.y) <= self.reach_m
            for p in (self._target, self._planned_goal)
        )
        if self._target is None or reached or self._failures > self.n_fail or self._time_spent > self.t_max:
            self._target = self._sample_target(grid=grid, frame=frame, pose=pose)
            self._planned_goal = None
            self._failures = 0
            self._time_spent = 0
        if self._target is None:
            self.last_status = "no-frontier"
            return self._fallback_action(collided=collided)
        self._no_frontier_steps = 0

        nav = self._navigator.step(grid=grid, frame=frame, pose=pose, goal=self._target)
        self._time_spent += 1
        if nav.action is None:
            self._failures += 1
            self.last_status = nav.status
            return int(self._rng.integers(3))
        gx, gy = frame.to_world(np.array([nav.goal_cell]))[0]
        self._planned_goal = (float(gx), float(gy))
        self.last_status = "ok"
        return int(nav.action)


def crop_mask(*, shape: tuple[int, int], frame: GridFrame, pose: Pose, size_m: float) -> np.ndarray:
    """Cells of a map whose centres lie in the agent's egocentric square crop of side ``size_m``
    (heading up: the square is rotated with the agent), i.e. what the coarse map input shows."""
    mask = np.zeros(shape, bool)
    half = size_m / 2.0
    reach = int(math.ceil(half * math.sqrt(2.0) / frame.cell_size)) + 1
    r, c = frame.to_cell(pose.x, pose.y)
    r0, r1 = max(r - reach, 0), min(r + reach + 1, shape[0])
    c0, c1 = max(c - reach, 0), min(c + reach + 1, shape[1])
    if r0 >= r1 or c0 >= c1:
        return mask
    rows, cols = np.mgrid[r0:r1, c0:c1]
    xs = frame.origin[0] + (cols + 0.5) * frame.cell_size - pose.x
    ys = frame.origin[1] + (rows + 0.5) * frame.cell_size - pose.y
    ch, sh = math.cos(pose.heading), math.sin(pose.heading)
    fwd, left = ch * xs + sh * ys, -sh * xs + ch * ys
    mask[r0:r1, c0:c1] = (np.abs(fwd) <= half) & (np.abs(left) <= half)
    return mask


class FrontierPolicy(Policy):
    """The paper's frontier-exploration (appendix, Algorithm 2).

    DetectFrontiers on the egocentric coarse crop of the agent's map (side S_coarse: 10 m
    avd-like, 20 m mp3d-like; FREE cells 4-adjacent to UNKNOWN, grouped by OpenCV contours);
    SampleTarget: one of the ``top_k`` = 3 longest at random, a random cell of it; navigate with
    A* on the processed map (:class:`core.planning.MapNavigator`, no trail), replanning every
    step; a failed plan is a random action and one failure; a new target after more than
    ``n_fail`` = 2 failures, after ``t_max`` steps (20 avd-like, 200 mp3d-like) or once within
    ``reach_m`` of it. A refused move (the collision bit: a wall the map does not show, or on a
    graph backend a node with no edge in that heading) is a failure too, the cells ahead are
    marked blocked for planning, and the next action is never a forward move from the same
    pose, so the agent cannot stay stuck pushing forward. With no frontier in the crop it takes
    random actions (a turn right after a refused move). Reads only ``info['map']``,
    ``info['estimated_pose']`` and the collision bit.
    """

    id = "frontier"
    description = "The paper's frontier exploration: one of the 3 longest frontiers of the coarse crop, A*."

    def __init__(
        self,
        *,
        n_fail: Annotated[int, Opt("failed plans (collisions) before a new target is drawn", ge=0)] = 2,
        t_max: Annotated[
            int | None,
            Opt(
                "steps before a new target is drawn (paper Appendix E: 20 AVD / 200 MP3D)",
                ge=1,
                profile="frontier_t_max",
            ),
        ] = None,
        top_k: Annotated[int, Opt("targets are drawn from the top_k longest frontiers", ge=1)] = 3,
        crop_m: Annotated[
            float | None,
            Opt(
                "side of the map crop searched for frontiers (default: the coarse crop S_coarse)",
                gt=0,
                profile="map.s_coarse",
            ),
        ] = None,
        reach_m: Annotated[
            float | None,
            Opt(
                "a target within this distance is reached (default: PointNav's success radius)",
                gt=0,
                profile="success_radius_m",
            ),
        ] = None,
        close_px: Annotated[int, Opt("morphological closing of the map before planning, cells", ge=1)] = 3,
    ) -> None:
        """``t_max`` defaults by profile (avd-like 20, mp3d-like 200), ``crop_m`` to the profile's
        S_coarse, ``reach_m`` to PointNav's success radius (0.5 m avd-like, 0.25 m mp3d-like)."""
        for name, value, low in (("n_fail", n_fail, 0), ("top_k", top_k, 1), ("close_px", close_px, 1)):
            ok = isinstance(value, int) and not isinstance(value, bool) and value >= low
            _require(ok, name, f"an integer >= {low}", value, "frontier")
        ok = t_max is None or (isinstance(t_max, int) and not isinstance(t_max, bool) and t_max >= 1)
        _require(ok, "t_max", "a positive integer or null", t_max, "frontier")
        for name, value in (("crop_m", crop_m), ("reach_m", reach_m)):
            ok = value is None or (isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0)
            _require(ok, name, "a positive number or null", value, "frontier")
        self.n_fail, self.t_max_option, self.top_k = n_fail, t_max, top_k
        self.crop_m_option, self.reach_m_option, self.close_px = crop_m, reach_m, close_px
        self._navigator: MapNavigator | None = None
        self.failures_total = 0  # refused moves + failed plans over the episode (diagnostics)
        self.last_status = "idle"

    def reset(self, *, context: EpisodeContext, seed: int) -> None:
        profile = context.profile
        self._motion = context.motion
        self.t_max = self.t_max_option if self.t_max_option is not None else profile.frontier_t_max
        self.crop_m = self.crop_m_option or profile.map.s_coarse
        self.reach_m = self.reach_m_option if self.reach_m_option is not None else profile.success_radius_m
        self._navigator = MapNavigator(motion=context.motion, close_px=self.close_px, use_trail=False)
        self._rng = np.random.default_rng(seed)
        self._target: tuple[float, float] | None = None
        self._failures = 0
        self._time_spent = 0
        self.failures_total = 0
        self.targets_sampled = 0
        self.last_status = "idle"

    @property
    def target(self) -> tuple[float, float] | None:
        """The current frontier target in world (estimated-frame) coordinates."""
        return self._target

    def frontiers(self, *, grid: np.ndarray, frame: GridFrame, pose: Pose) -> list[np.ndarray]:
        """Frontiers of the egocentric coarse crop, longest first (cells in reach left out)."""
        inside = crop_mask(shape=grid.shape, frame=frame, pose=pose, size_m=self.crop_m)
        # Outside the crop is neither FREE nor UNKNOWN: the crop's own border is no frontier.
        cropped = np.where(inside, grid, np.uint8(255)).astype(grid.dtype)
        exclude = np.zeros(grid.shape, bool)
        cell = frame.to_cell(pose.x, pose.y)
        radius = int(math.ceil(self.reach_m / frame.cell_size))
        exclude[max(cell[0] - radius, 0) : max(cell[0] + radius + 1, 0),
                max(cell[1] - radius, 0) : max(cell[1] + radius + 1, 0)] = True  # fmt: skip
        return detect_frontiers(cropped, exclude=exclude)

    def _sample_target(self, *, grid: np.ndarray, frame: GridFrame, pose: Pose) -> tuple[float, float] | None:
        frontiers = self.frontiers(grid=grid, frame=frame, pose=pose)
        self.targets_sampled += 1
        if not frontiers:
            return None
        chosen = frontiers[int(self._rng.integers(min(self.top_k, len(frontiers))))]
        r, c = chosen[int(self._rng.integers(len(chosen)))]
        x, y = frame.to_world(np.array([[r, c]]))[0]
        return float(x), float(y)

    def act(self, *, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        if self._navigator is None:
            raise RuntimeError("FrontierPolicy.act() called before reset()")
        occupancy = info["agent"]["map"]  # a fair policy: only the agent part of info
        pose: Pose = info["agent"]["estimated_pose"]
        grid = occupancy.grid
        frame = GridFrame.of(occupancy)
        refused = bool(int(np.asarray(observation.get("collision", 0))))
        if refused:  # a refused move is a collision: a failure of the current plan
            self._navigator.notify_collision(frame=frame, pose=pose)
            self._failures += 1
            self.failures_total += 1
        target = self._target
        reached = target is not None and math.hypot(target[0] - pose.x, target[1] - pose.y) <= self.reach_m
        if target is None or reached or self._failures > self.n_fail or self._time_spent > self.t_max:
            self._target = self._sample_target(grid=grid, frame=frame, pose=pose)
            self._failures = 0
            self._time_spent = 0
        if self._target is None:
            self.last_status = "no-frontier"
            action = int(self._rng.integers(3))
        else:
            nav = self._navigator.step(grid=grid, frame=frame, pose=pose, goal=self._target)
            self._time_spent += 1
            if nav.action is None:
                self._failures += 1
                self.failures_total += 1
                self.last_status = nav.status
                action = int(self._rng.integers(3))
            else:
                self.last_status = "ok"
                action = int(nav.action)
        if refused and action == Action.MOVE_FORWARD:
            # Never push forward again from where a move was just refused (a graph node with no
            # edge in this heading refuses it forever): turn instead.
            action = int(self._rng.choice([Action.TURN_LEFT, Action.TURN_RIGHT]))
            self.last_status = "refused-turn"
        return action


@hookimpl
def explore_register_policies(register):
    register(FrontierPolicy)
    register(FrontierPlusPolicy)
