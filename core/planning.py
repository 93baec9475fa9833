"""Planning on top-down grids: map processing, A*, and a rule-based waypoint controller.

This is the navigation machinery of the paper's Algorithm 1 (appendix "Navigation policy"),
shared by the ``frontier`` baseline, the oracles and the PointNav task. An agent's
{unknown, free, occupied} occupancy map is *processed* into a binary traversability grid
(unknown counts as free, occupied cells are morphologically closed and inflated by the agent's
radius with ``cv2.dilate``); A* (the C++ ``pyastar2d`` package, 8-connected, unit cost per
move) finds a path from the agent's cell to the goal cell; the controller turns toward a
waypoint on the path (the farthest one in straight-line sight, within a few look-aheads) until
it faces it within half a turn step, then moves forward. :class:`MapNavigator` replans every
step on a window around the explored part of the map (the rest of the map is unknown, hence
free, so a margin around it loses nothing), and after a collision it marks the cells ahead as
occupied in a local overlay before replanning. :class:`PathFollower` drives along a fixed path
(the oracles' true shortest paths) with the same waypoint rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import pyastar2d

from core.occupancy import OCCUPIED, UNKNOWN
from core.types import Action, MotionSpec, Pose

__all__ = [
    "GridFrame",
    "MapNavigator",
    "NavStep",
    "PathFollower",
    "WaypointController",
    "action_towards",
    "astar",
    "clear_disk",
    "collision_cells",
    "disk_kernel",
    "nearest_true",
    "path_cost",
    "pick_waypoint",
    "process_map",
    "smooth_waypoint",
    "visible_from",
    "wrap_angle",
]


# --------------------------------------------------------------------------- geometry


def wrap_angle(angle: float) -> float:
    """An angle in radians wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


@dataclass(frozen=True)
class GridFrame:
    """The affine world <-> cell mapping shared by ``OccupancyMap`` and ``NavGrid``.

    Row index grows with y and column with x (docs/contracts.md); ``origin`` is the world
    corner of cell (0, 0). Vectorised so paths convert without a Python loop.
    """

    origin: tuple[float, float]
    cell_size: float
    shape: tuple[int, int]

    @classmethod
    def of(cls, grid_owner: Any) -> GridFrame:
        """The frame of an ``OccupancyMap`` or ``NavGrid`` (anything with origin/cell_size/shape)."""
        return cls(
            origin=(float(grid_owner.origin[0]), float(grid_owner.origin[1])),
            cell_size=float(grid_owner.cell_size),
            shape=tuple(grid_owner.shape),
        )

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        return (
            int(math.floor((y - self.origin[1]) / self.cell_size)),
            int(math.floor((x - self.origin[0]) / self.cell_size)),
        )

    def to_world(self, cells: np.ndarray) -> np.ndarray:
        """(N, 2) rows/cols -> (N, 2) world x/y of the cell centres."""
        cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        x = self.origin[0] + (cells[:, 1] + 0.5) * self.cell_size
        y = self.origin[1] + (cells[:, 0] + 0.5) * self.cell_size
        return np.stack([x, y], axis=1)

    def in_bounds(self, cell: tuple[int, int]) -> bool:
        return 0 <= cell[0] < self.shape[0] and 0 <= cell[1] < self.shape[1]


def disk_kernel(radius_cells: int) -> np.ndarray:
    """A filled disc structuring element of the given radius (radius 0 is a single cell)."""
    r = max(int(radius_cells), 0)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def clear_disk(mask: np.ndarray, *, cell: tuple[int, int], radius_cells: int, value: bool) -> None:
    """Set the cells of ``mask`` within ``radius_cells`` of ``cell`` to ``value``, in place."""
    r = max(int(radius_cells), 0)
    h, w = mask.shape
    r0, r1 = max(cell[0] - r, 0), min(cell[0] + r + 1, h)
    c0, c1 = max(cell[1] - r, 0), min(cell[1] + r + 1, w)
    if r0 >= r1 or c0 >= c1:
        return
    rr, cc = np.ogrid[r0:r1, c0:c1]
    inside = (rr - cell[0]) ** 2 + (cc - cell[1]) ** 2 <= r * r
    mask[r0:r1, c0:c1][inside] = value


def nearest_true(mask: np.ndarray, *, cell: tuple[int, int], max_radius_cells: int) -> tuple[int, int] | None:
    """The True cell of ``mask`` nearest (Euclidean) to ``cell`` within a square window, or None."""
    r = max(int(max_radius_cells), 0)
    h, w = mask.shape
    r0, r1 = max(cell[0] - r, 0), min(cell[0] + r + 1, h)
    c0, c1 = max(cell[1] - r, 0), min(cell[1] + r + 1, w)
    if r0 >= r1 or c0 >= c1:
        return None
    rows, cols = np.nonzero(mask[r0:r1, c0:c1])
    if rows.size == 0:
        return None
    d2 = (rows + r0 - cell[0]) ** 2 + (cols + c0 - cell[1]) ** 2
    k = int(np.argmin(d2))
    if d2[k] > r * r:
        return None
    return int(rows[k] + r0), int(cols[k] + c0)


# --------------------------------------------------------------------------- map processing


def process_map(
    *, grid: np.ndarray, cell_size: float, agent_radius: float, close_px: int = 3, overlay: np.ndarray | None = None
) -> np.ndarray:
    """ProcessMap of the paper: an occupancy grid -> boolean traversability (True = free).

    UNKNOWN and FREE both count as free; OCCUPIED cells (plus ``overlay``, e.g. collision
    marks) are morphologically closed with a ``close_px`` square kernel to fill small holes in
    walls, then dilated by a disc of the agent's radius so the agent's *centre* may stand on
    every remaining free cell.
    """
    obstacles = (grid == OCCUPIED).astype(np.uint8)
    if overlay is not None:
        obstacles |= overlay.astype(np.uint8)
    if close_px > 1:
        obstacles = cv2.morphologyEx(obstacles, cv2.MORPH_CLOSE, np.ones((close_px, close_px), np.uint8))
    radius_cells = int(math.ceil(agent_radius / cell_size))
    if radius_cells > 0:
        obstacles = cv2.dilate(obstacles, disk_kernel(radius_cells))
    return obstacles == 0


# --------------------------------------------------------------------------- A*


def astar(
    *, traversable: np.ndarray, start: tuple[int, int], goal: tuple[int, int], allow_diagonal: bool = True
) -> np.ndarray | None:
    """A shortest path (pyastar2d, unit cost per move) from ``start`` to ``goal`` cells.

    Returns an (N, 2) int array of rows/cols including both ends, or None when the goal is
    unreachable, either end is outside the grid, or the goal cell is not traversable. The start
    cell's own traversability is ignored (A* pays for the cells it *enters*).
    """
    h, w = traversable.shape
    for r, c in (start, goal):
        if not (0 <= r < h and 0 <= c < w):
            return None
    if not traversable[goal]:
        return None
    weights = np.where(traversable, np.float32(1.0), np.float32(np.inf)).astype(np.float32)
    weights[start] = 1.0  # pyastar2d requires min weight >= 1 only; keep the start enterable
    path = pyastar2d.astar_path(weights, tuple(map(int, start)), tuple(map(int, goal)), allow_diagonal=allow_diagonal)
    return None if path is None else np.asarray(path, dtype=np.int64)


def path_cost(path: np.ndarray) -> float:
    """Unit-cost length of a cell path: the number of moves (what :func:`astar` minimises)."""
    return float(max(len(path) - 1, 0))


def collision_cells(
    *, frame: GridFrame, pose: Pose, agent_radius: float, forward_m: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Cells to mark blocked after a collision: where the obstacle may be.

    A blocked forward move means something lay in the region the agent's body would have swept:
    across its width (a flank may have hit), from one cell beyond its radius to ``forward_m``
    plus its radius ahead (backends test the whole move, not its first centimetres). Without
    ``forward_m`` only the nearest row is marked. The agent's own cell is never included.
    """
    r, s = agent_radius, frame.cell_size
    c, sn = math.cos(pose.heading), math.sin(pose.heading)
    lateral = np.arange(-r, r + 1e-9, s / 2)
    ahead = np.arange(r + s, (forward_m if forward_m is not None else s) + r + 1e-9, s / 2)
    along, across = np.meshgrid(ahead, lateral, indexing="ij")
    xs = (pose.x + along * c - across * sn).ravel()
    ys = (pose.y + along * sn + across * c).ravel()
    rows = np.floor((ys - frame.origin[1]) / s).astype(np.int64)
    cols = np.floor((xs - frame.origin[0]) / s).astype(np.int64)
    own = frame.to_cell(pose.x, pose.y)
    keep = (rows >= 0) & (rows < frame.shape[0]) & (cols >= 0) & (cols < frame.shape[1])
    keep &= (rows != own[0]) | (cols != own[1])
    return rows[keep], cols[keep]


# --------------------------------------------------------------------------- control


def action_towards(*, pose: Pose, target: tuple[float, float], turn_rad: float) -> Action:
    """get_action of the paper: forward when facing ``target`` within half a turn step, else turn."""
    bearing = math.atan2(target[1] - pose.y, target[0] - pose.x)
    error = wrap_angle(bearing - pose.heading)
    # A small epsilon so an error of exactly half a step (e.g. after quantised turns) goes forward.
    if abs(error) <= turn_rad / 2.0 + 1e-6:
        return Action.MOVE_FORWARD
    return Action.TURN_LEFT if error > 0 else Action.TURN_RIGHT


@dataclass
class WaypointController:
    """:func:`action_towards` with hysteresis against left-right dithering.

    When a waypoint lies between two reachable headings and the plan (or the map) shifts a
    little from step to step, the plain rule can alternate left/right forever. After a turn, a
    turn the other way is replaced by forward whenever the waypoint is within one full turn
    step, which ends the dither without ever driving more than a step off the bearing.
    """

    turn_rad: float
    last: Action | None = None

    def __call__(self, *, pose: Pose, target: tuple[float, float]) -> Action:
        action = action_towards(pose=pose, target=target, turn_rad=self.turn_rad)
        if action != Action.MOVE_FORWARD and self.last not in (None, Action.MOVE_FORWARD, action):
            error = wrap_angle(math.atan2(target[1] - pose.y, target[0] - pose.x) - pose.heading)
            if abs(error) <= self.turn_rad + 1e-6:
                action = Action.MOVE_FORWARD
        self.last = action
        return action


def pick_waypoint(*, path_xy: np.ndarray, position: tuple[float, float], lookahead_m: float) -> tuple[float, float]:
    """The first path point, after the one nearest the agent, at least ``lookahead_m`` away
    (the last point if none is); ``path_xy`` is (N, 2) world coordinates."""
    p = np.asarray(position, dtype=np.float64)
    d = np.linalg.norm(path_xy - p, axis=1)
    nearest = int(np.argmin(d))
    ahead = np.nonzero(d[nearest:] >= lookahead_m)[0]
    k = nearest + int(ahead[0]) if ahead.size else len(path_xy) - 1
    return float(path_xy[k, 0]), float(path_xy[k, 1])


def visible_from(*, free: np.ndarray, origin: tuple[float, float], cells: np.ndarray) -> np.ndarray:
    """For each of ``cells`` (N, 2), whether the straight segment from ``origin`` to the cell's
    centre stays on free cells. ``origin`` is in continuous cell coordinates (row, col), so an
    agent anywhere inside its cell is tested from where it really is (an integer origin is
    taken as that cell's centre). Segments are sampled at third-cell spacing, all at once.
    """
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2) + 0.5
    if len(cells) == 0:
        return np.zeros(0, bool)
    o = np.asarray(origin, dtype=np.float64)
    if np.issubdtype(np.asarray(origin).dtype, np.integer):
        o = o + 0.5
    n_samples = int(np.ceil(np.abs(cells - o).max() * 3)) + 2
    t = np.linspace(0.0, 1.0, n_samples)[None, :, None]
    pts = np.floor(o + t * (cells[:, None, :] - o)).astype(np.int64)  # (N, S, 2)
    h, w = free.shape
    inside = (pts[..., 0] >= 0) & (pts[..., 0] < h) & (pts[..., 1] >= 0) & (pts[..., 1] < w)
    ok = np.zeros(inside.shape, bool)
    ok[inside] = free[pts[..., 0][inside], pts[..., 1][inside]]
    ok[:, 0] = True  # the origin itself may be an (already cleared) obstacle
    return np.asarray(ok.all(axis=1))


def smooth_waypoint(
    *,
    free: np.ndarray,
    path: np.ndarray,
    start: tuple[float, float],
    min_cells: float,
    max_cells: float,
    margin_cells: int = 1,
) -> tuple[int, int]:
    """String-pulling: the farthest cell of ``path`` (within ``max_cells``) seen in a straight
    line from ``start``, so the unit-cost A* zig-zags (many equal-cost 8-connected paths) do
    not steer the agent. Sight is first tested with ``margin_cells`` of clearance (``free``
    eroded), since the agent is anywhere inside its cell, not at its centre; then without. A
    mask's answer counts only if it is two cells away or more (or the path's end); if no
    mask gives one, the first cell at least ``min_cells`` along the path is returned.
    ``start`` is the agent's position in continuous cell coordinates (see :func:`visible_from`)."""
    o = np.asarray(start, dtype=np.float64) + (0.5 if np.issubdtype(np.asarray(start).dtype, np.integer) else 0.0)
    d = np.linalg.norm(path + 0.5 - o, axis=1)
    # Only the prefix of the path inside the disc: a path may leave it and re-enter later.
    beyond = np.nonzero(d > max_cells)[0]
    prefix_end = int(beyond[0]) if beyond.size else len(path)
    if prefix_end > 1:
        masks = [free]
        if margin_cells > 0:
            masks.insert(
                0,
                cv2.erode(
                    free.astype(np.uint8), disk_kernel(margin_cells), borderType=cv2.BORDER_CONSTANT, borderValue=1
                )
                > 0,
            )
        for mask in masks:
            seen = visible_from(free=mask, origin=start, cells=path[1:prefix_end])
            if seen.any():
                k = 1 + int(np.nonzero(seen)[0][-1])
                # A waypoint in or next to the agent's own cell gives no bearing (the agent would
                # turn toward its cell centre): then try the next, laxer mask.
                if d[k] >= min(min_cells, 2.0) or k == len(path) - 1:
                    return int(path[k, 0]), int(path[k, 1])
    ahead = np.nonzero(d >= min_cells)[0]
    k = int(ahead[0]) if ahead.size else len(path) - 1
    return int(path[k, 0]), int(path[k, 1])


@dataclass(frozen=True)
class NavStep:
    """One navigation decision: the action (None when no path exists) and why."""

    action: Action | None
    status: str  # "ok", "no-path", "out-of-map"
    path_xy: np.ndarray | None = None  # (N, 2) world waypoints of the plan
    goal_cell: tuple[int, int] | None = None  # the goal actually planned to (after snapping)


@dataclass
class MapNavigator:
    """A* navigation on an agent's occupancy map, replanning at every step (paper Algorithm 1).

    Bad inputs are handled, never raised: when closing/inflation swallowed the agent's own cell
    (the paper's main cause of "no path") the inflation around it is cleared; cells the agent
    has stood on (its trail) stay traversable; a goal inside an obstacle or in a pocket the
    agent cannot reach is snapped to the nearest reachable cell within ``goal_snap_m``; a goal
    or agent outside the map gives status "out-of-map"; a goal farther than that from anything
    reachable gives status "no-path" (the caller then acts randomly, as in the paper). After a
    collision the cells ahead are marked occupied in an overlay. The waypoint is string-pulled
    along the path and the controller has hysteresis against left-right dithering.
    Planning runs on the bounding box of the known cells plus ``window_margin_m`` (clipped to
    the map, so a map smaller than the window is simply used whole).
    """

    motion: MotionSpec
    close_px: int = 3
    lookahead_m: float | None = None  # default: 2 forward steps
    window_margin_m: float = 3.0
    goal_snap_m: float | None = None  # default: agent radius + 2 forward steps
    use_trail: bool = True  # cells the agent has stood on stay traversable (see _record_trail)
    overlay: np.ndarray | None = field(default=None, repr=False)
    trail: np.ndarray | None = field(default=None, repr=False)
    _last_cell: tuple[int, int] | None = field(default=None, repr=False)
    _controller: WaypointController | None = field(default=None, repr=False)

    def reset(self) -> None:
        """Forget the collision overlay, the trail and the controller state (every episode)."""
        self.overlay = None
        self.trail = None
        self._last_cell = None
        self._controller = None

    def _record_trail(self, *, frame: GridFrame, cell: tuple[int, int]) -> None:
        """Draw the segment from the last planning position to this one into the trail.

        Where the agent's centre has been is traversable whatever the map says: inflation
        rounded up to whole cells, plus closing, can otherwise shut the narrow passage the agent
        has just come through and leave it walled in (the paper's frontier agent "gets stuck").
        Jumps longer than a metre (a new episode, a relocalised pose) are not drawn.
        """
        if not self.use_trail:
            return
        if self.trail is None or self.trail.shape != tuple(frame.shape):
            self.trail = np.zeros(frame.shape, bool)
            self._last_cell = None
        last = self._last_cell if self._last_cell is not None else cell
        if math.hypot(cell[0] - last[0], cell[1] - last[1]) * frame.cell_size > 1.0:
            last = cell
        r0, r1 = min(last[0], cell[0]), max(last[0], cell[0]) + 1
        c0, c1 = min(last[1], cell[1]), max(last[1], cell[1]) + 1
        patch = np.zeros((r1 - r0, c1 - c0), np.uint8)
        cv2.line(patch, (last[1] - c0, last[0] - r0), (cell[1] - c0, cell[0] - r0), 1, thickness=1)
        self.trail[r0:r1, c0:c1] |= patch > 0
        self._last_cell = cell

    def _overlay_for(self, shape: tuple[int, int]) -> np.ndarray:
        if self.overlay is None or self.overlay.shape != tuple(shape):
            self.overlay = np.zeros(shape, dtype=bool)
        return self.overlay

    def notify_collision(self, *, frame: GridFrame, pose: Pose) -> None:
        """Mark the cells just ahead of the agent occupied (the forward motion was blocked)."""
        rows, cols = collision_cells(
            frame=frame, pose=pose, agent_radius=self.motion.agent_radius, forward_m=self.motion.forward_m
        )
        self._overlay_for(frame.shape)[rows, cols] = True

    @property
    def _snap_m(self) -> float:
        if self.goal_snap_m is not None:
            return self.goal_snap_m
        return self.motion.agent_radius + 2 * self.motion.forward_m

    def _processed_window(
        self, *, grid: np.ndarray, frame: GridFrame, start: tuple[int, int], extra: tuple[int, int] | None
    ) -> tuple[int, int, np.ndarray]:
        """(r0, c0, free): the processed map on the planning window, the agent's disc cleared.

        The window is the known cells' bounding box + ``window_margin_m``, always holding
        ``start`` and ``extra`` (the goal), clipped to the map.
        """
        s = frame.cell_size
        known = grid != UNKNOWN
        known_rows = np.nonzero(known.any(axis=1))[0]
        known_cols = np.nonzero(known.any(axis=0))[0]
        margin = int(math.ceil(self.window_margin_m / s))
        pts = [start] + ([extra] if extra is not None else [])
        rows = [p[0] for p in pts] + ([known_rows[0], known_rows[-1]] if known_rows.size else [])
        cols = [p[1] for p in pts] + ([known_cols[0], known_cols[-1]] if known_cols.size else [])
        r0, r1 = max(min(rows) - margin, 0), min(max(rows) + margin + 1, grid.shape[0])
        c0, c1 = max(min(cols) - margin, 0), min(max(cols) + margin + 1, grid.shape[1])
        overlay = self.overlay[r0:r1, c0:c1] if self.overlay is not None else None
        free = process_map(
            grid=grid[r0:r1, c0:c1],
            cell_size=s,
            agent_radius=self.motion.agent_radius,
            close_px=self.close_px,
            overlay=overlay,
        )
        # Own cell: when closing/inflation swallowed the agent (the paper's main cause of "no
        # path"), drop the inflation around it (raw obstacles stay) and free its cell. Only then:
        # clearing always would let plans graze obstacles right in front of the agent.
        local_start = (start[0] - r0, start[1] - c0)
        if not free[local_start]:
            radius_cells = int(math.ceil(self.motion.agent_radius / s))
            raw_obstacle = grid[r0:r1, c0:c1] == OCCUPIED
            if overlay is not None:
                raw_obstacle = raw_obstacle | overlay
            near = np.zeros_like(free)
            clear_disk(near, cell=local_start, radius_cells=radius_cells, value=True)
            free[near] = ~raw_obstacle[near]
            free[local_start] = True
        if self.trail is not None and self.trail.shape == grid.shape:
            free |= self.trail[r0:r1, c0:c1]
        return r0, c0, free

    def reachable(self, *, grid: np.ndarray, frame: GridFrame, pose: Pose) -> np.ndarray:
        """Map-sized mask of the cells a plan from ``pose`` could end at: the agent's connected
        component of the processed map, grown by the goal-snapping radius (as goals are snapped)."""
        start = frame.to_cell(pose.x, pose.y)
        out = np.zeros(grid.shape, bool)
        if not frame.in_bounds(start):
            return out
        r0, c0, free = self._processed_window(grid=grid, frame=frame, start=start, extra=None)
        _, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=8)
        component = (labels == labels[start[0] - r0, start[1] - c0]).astype(np.uint8)
        grown = cv2.dilate(component, disk_kernel(int(math.ceil(self._snap_m / frame.cell_size))))
        out[r0 : r0 + free.shape[0], c0 : c0 + free.shape[1]] = grown > 0
        return out

    def step(self, *, grid: np.ndarray, frame: GridFrame, pose: Pose, goal: tuple[float, float]) -> NavStep:
        """Plan from ``pose`` to world point ``goal`` on ``grid`` and pick the next action."""
        start = frame.to_cell(pose.x, pose.y)
        goal_cell = frame.to_cell(*goal)
        if not (frame.in_bounds(start) and frame.in_bounds(goal_cell)):
            return NavStep(action=None, status="out-of-map")
        s = frame.cell_size
        self._record_trail(frame=frame, cell=start)
        r0, c0, free = self._processed_window(grid=grid, frame=frame, start=start, extra=goal_cell)
        local_start = (start[0] - r0, start[1] - c0)
        local_goal = (goal_cell[0] - r0, goal_cell[1] - c0)
        # A goal in an obstacle, or in a free pocket the agent cannot reach (a frontier seen
        # under furniture), is snapped to the nearest cell the agent *can* reach, if one lies
        # within goal_snap_m: the agent then gets as close to it as the map allows.
        _, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=8)
        mine = labels[local_start]
        if not free[local_goal] or labels[local_goal] != mine:
            snapped = nearest_true(labels == mine, cell=local_goal, max_radius_cells=int(math.ceil(self._snap_m / s)))
            if snapped is None:
                return NavStep(action=None, status="no-path")
            local_goal = snapped
        path = astar(traversable=free, start=local_start, goal=local_goal)
        if path is None:
            return NavStep(action=None, status="no-path", goal_cell=(local_goal[0] + r0, local_goal[1] + c0))
        global_goal = (local_goal[0] + r0, local_goal[1] + c0)
        path_xy = frame.to_world(path + np.array([r0, c0]))
        lookahead = self.lookahead_m if self.lookahead_m is not None else 2 * self.motion.forward_m
        here = ((pose.y - frame.origin[1]) / s - r0, (pose.x - frame.origin[0]) / s - c0)
        wp = smooth_waypoint(
            free=free, path=path, start=here, min_cells=lookahead / s, max_cells=max(4 * lookahead, 1.0) / s
        )
        waypoint = tuple(frame.to_world(np.array([[wp[0] + r0, wp[1] + c0]]))[0])
        if self._controller is None:
            self._controller = WaypointController(turn_rad=math.radians(self.motion.turn_deg))
        action = self._controller(pose=pose, target=waypoint)
        return NavStep(action=action, status="ok", path_xy=path_xy, goal_cell=global_goal)


@dataclass
class PathFollower:
    """Follows a fixed world path (e.g. a true shortest path of a NavGrid) with the controller.

    With ``free``/``frame`` (the grid the path was planned on) the waypoint is string-pulled:
    the farthest path point in straight-line sight, so the agent does not cut corners of the
    8-connected path. ``action`` returns None once the agent strays more than
    ``max_deviation_m`` from the path, so the owner can replan; it never plans itself.
    """

    path_xy: np.ndarray  # (N, 2) world waypoints
    motion: MotionSpec
    free: np.ndarray | None = None  # (H, W) bool traversability the path lies on
    frame: GridFrame | None = None
    lookahead_m: float | None = None
    max_deviation_m: float | None = None
    _controller: WaypointController | None = field(default=None, repr=False)

    def action(self, *, pose: Pose) -> Action | None:
        if len(self.path_xy) == 0:
            return None
        dist = np.linalg.norm(self.path_xy - np.array([pose.x, pose.y]), axis=1)
        nearest = int(np.argmin(dist))
        limit = self.max_deviation_m if self.max_deviation_m is not None else 2 * self.motion.forward_m
        if dist[nearest] > limit:
            return None
        lookahead = self.lookahead_m if self.lookahead_m is not None else 2 * self.motion.forward_m
        if self.free is not None and self.frame is not None:
            s = self.frame.cell_size
            rest = self.path_xy[nearest:]
            cells = np.stack(
                [np.floor((rest[:, 1] - self.frame.origin[1]) / s), np.floor((rest[:, 0] - self.frame.origin[0]) / s)],
                axis=1,
            ).astype(np.int64)
            start = self.frame.to_cell(pose.x, pose.y)
            here = ((pose.y - self.frame.origin[1]) / s, (pose.x - self.frame.origin[0]) / s)
            path = np.concatenate([np.array([start]), cells])
            wp = smooth_waypoint(
                free=self.free, path=path, start=here, min_cells=lookahead / s, max_cells=max(4 * lookahead, 1.0) / s
            )
            waypoint = tuple(self.frame.to_world(np.array([wp]))[0])
        else:
            waypoint = pick_waypoint(path_xy=self.path_xy, position=(pose.x, pose.y), lookahead_m=lookahead)
        if self._controller is None:
            self._controller = WaypointController(turn_rad=math.radians(self.motion.turn_deg))
        return self._controller(pose=pose, target=waypoint)
