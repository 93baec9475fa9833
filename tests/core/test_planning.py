"""Tests of core.planning: A* optimality, map processing, the controller and MapNavigator's bad inputs."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from core.occupancy import FREE, OCCUPIED, UNKNOWN
from core.planning import (
    GridFrame,
    MapNavigator,
    PathFollower,
    WaypointController,
    action_towards,
    astar,
    path_cost,
    pick_waypoint,
    process_map,
    smooth_waypoint,
    visible_from,
)
from core.types import Action, MotionSpec, Pose


def _grid_graph_cost(traversable: np.ndarray, start, goal, diagonal: bool) -> float:
    """Independent answer: networkx shortest path on the grid graph, unit cost per move."""
    g = nx.Graph()
    h, w = traversable.shape
    steps = [(0, 1), (1, 0)] + ([(1, 1), (1, -1)] if diagonal else [])
    for r in range(h):
        for c in range(w):
            if not traversable[r, c]:
                continue
            for dr, dc in steps:
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and traversable[rr, cc]:
                    g.add_edge((r, c), (rr, cc))
    try:
        return float(nx.shortest_path_length(g, start, goal))
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return math.inf


def test_astar_known_answer_around_a_wall():
    t = np.ones((5, 5), bool)
    t[0:4, 2] = False  # a wall with a gap at the bottom
    path = astar(traversable=t, start=(0, 0), goal=(0, 4))
    # Chebyshev moves: (0,0)->(4,2) is 4 moves, (4,2)->(0,4) another 4.
    assert path_cost(path) == 8
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (0, 4)
    assert all(t[r, c] for r, c in path)
    steps = np.abs(np.diff(path, axis=0))
    assert steps.max() == 1 and (steps.sum(axis=1) >= 1).all()


def test_astar_open_grid_is_chebyshev_and_four_connected_is_manhattan():
    t = np.ones((12, 9), bool)
    assert path_cost(astar(traversable=t, start=(1, 2), goal=(10, 7))) == 9
    assert path_cost(astar(traversable=t, start=(1, 2), goal=(10, 7), allow_diagonal=False)) == 14


@pytest.mark.parametrize("seed", range(6))
def test_astar_matches_graph_shortest_path_on_random_mazes(seed):
    rng = np.random.default_rng(seed)
    t = rng.random((18, 18)) > 0.3
    t[0, 0] = t[17, 17] = True
    for diagonal in (True, False):
        expected = _grid_graph_cost(t, (0, 0), (17, 17), diagonal)
        path = astar(traversable=t, start=(0, 0), goal=(17, 17), allow_diagonal=diagonal)
        if math.isinf(expected):
            assert path is None
        else:
            assert path is not None and path_cost(path) == expected


def test_astar_unreachable_blocked_and_outside_goals_return_none():
    t = np.ones((6, 6), bool)
    t[:, 3] = False
    assert astar(traversable=t, start=(0, 0), goal=(0, 5)) is None
    assert astar(traversable=t, start=(0, 0), goal=(0, 3)) is None  # goal itself blocked
    assert astar(traversable=t, start=(0, 0), goal=(9, 9)) is None
    blocked_start = t.copy()
    blocked_start[0, 0] = False  # the start's own traversability is ignored
    assert astar(traversable=blocked_start, start=(0, 0), goal=(5, 0)) is not None


def test_process_map_unknown_is_free_closes_holes_and_inflates():
    grid = np.full((30, 30), UNKNOWN, np.uint8)
    grid[:, :15] = FREE
    grid[5:25, 15] = OCCUPIED
    grid[14, 15] = FREE  # a one-cell hole in the wall: closed
    free = process_map(grid=grid, cell_size=0.1, agent_radius=0.2, close_px=3)
    assert free[0, 0] and free[0, 29]  # unknown and free both traversable
    assert not free[14, 15]  # the hole was closed
    assert not free[14, 13] and not free[14, 17]  # inflated by 2 cells on each side
    assert free[14, 12] and free[14, 18]
    no_close = process_map(grid=grid, cell_size=0.1, agent_radius=0.0, close_px=1)
    assert no_close[14, 15]


def test_action_towards_turns_within_half_a_step():
    turn = math.radians(30)
    pose = Pose(0.0, 0.0, 0.0)
    assert action_towards(pose=pose, target=(1.0, 0.2), turn_rad=turn) == Action.MOVE_FORWARD  # 11 deg
    assert action_towards(pose=pose, target=(1.0, 0.5), turn_rad=turn) == Action.TURN_LEFT  # 27 deg
    assert action_towards(pose=pose, target=(1.0, -0.5), turn_rad=turn) == Action.TURN_RIGHT
    assert action_towards(pose=pose, target=(-1.0, 0.01), turn_rad=turn) == Action.TURN_LEFT


def test_pick_waypoint_looks_ahead_along_the_path():
    path = np.stack([np.linspace(0, 2, 21), np.zeros(21)], axis=1)
    assert pick_waypoint(path_xy=path, position=(0.5, 0.0), lookahead_m=0.5) == pytest.approx((1.0, 0.0))
    assert pick_waypoint(path_xy=path, position=(1.9, 0.0), lookahead_m=0.5) == pytest.approx((2.0, 0.0))


def _room_frame(n=60, s=0.1):
    return GridFrame(origin=(0.0, 0.0), cell_size=s, shape=(n, n))


def test_navigator_reaches_goal_around_a_wall_by_simulation():
    """Drive a point agent with the navigator's actions on a known map: it must arrive."""
    motion = MotionSpec(forward_m=0.25, turn_deg=10.0, agent_radius=0.18)
    frame = _room_frame()
    grid = np.full(frame.shape, FREE, np.uint8)
    grid[0:45, 30] = OCCUPIED  # wall x = 3.0 m, open for y > 4.5 m
    nav = MapNavigator(motion=motion)
    pose, goal = Pose(1.0, 1.0, 0.0), (5.0, 1.0)
    for _ in range(300):
        step = nav.step(grid=grid, frame=frame, pose=pose, goal=goal)
        assert step.status == "ok"
        if step.action == Action.MOVE_FORWARD:
            nxt = Pose(pose.x + 0.25 * math.cos(pose.heading), pose.y + 0.25 * math.sin(pose.heading), pose.heading)
            assert grid[frame.to_cell(nxt.x, nxt.y)] != OCCUPIED, "navigator drove into the wall"
            pose = nxt
        else:
            sign = 1 if step.action == Action.TURN_LEFT else -1
            pose = Pose(pose.x, pose.y, pose.heading + sign * math.radians(10))
        if math.hypot(pose.x - goal[0], pose.y - goal[1]) < 0.25:
            break
    assert math.hypot(pose.x - goal[0], pose.y - goal[1]) < 0.25


def test_navigator_own_cell_occupied_is_cleared_before_planning():
    motion = MotionSpec(agent_radius=0.18)
    frame = _room_frame()
    grid = np.full(frame.shape, FREE, np.uint8)
    pose = Pose(2.05, 2.05, 0.0)
    grid[frame.to_cell(pose.x, pose.y)] = OCCUPIED  # the agent's own cell (map noise)
    grid[21, 21:25] = OCCUPIED  # and an obstacle right beside it: inflation covers the agent
    step = MapNavigator(motion=motion).step(grid=grid, frame=frame, pose=pose, goal=(5.0, 5.0))
    assert step.status == "ok" and step.action is not None


def test_navigator_unreachable_and_out_of_map_goals_give_status_not_crash():
    motion = MotionSpec()
    frame = _room_frame()
    grid = np.full(frame.shape, FREE, np.uint8)
    grid[:, 30] = OCCUPIED  # a full wall
    nav = MapNavigator(motion=motion)
    step = nav.step(grid=grid, frame=frame, pose=Pose(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    assert step.action is None and step.status == "no-path"
    step = nav.step(grid=grid, frame=frame, pose=Pose(1.0, 1.0, 0.0), goal=(50.0, 1.0))
    assert step.action is None and step.status == "out-of-map"


def test_navigator_goal_inside_obstacle_is_snapped():
    frame = _room_frame()
    grid = np.full(frame.shape, FREE, np.uint8)
    grid[30:33, 30:33] = OCCUPIED
    step = MapNavigator(motion=MotionSpec()).step(grid=grid, frame=frame, pose=Pose(1.0, 1.0, 0.0), goal=(3.15, 3.15))
    assert step.status == "ok"
    assert process_map(grid=grid, cell_size=0.1, agent_radius=0.18)[step.goal_cell]


def test_navigator_map_smaller_than_window_is_used_whole():
    frame = GridFrame(origin=(0.0, 0.0), cell_size=0.1, shape=(8, 8))
    grid = np.full(frame.shape, FREE, np.uint8)
    nav = MapNavigator(motion=MotionSpec(agent_radius=0.05), window_margin_m=100.0)
    step = nav.step(grid=grid, frame=frame, pose=Pose(0.15, 0.15, 0.0), goal=(0.65, 0.65))
    assert step.status == "ok" and step.path_xy is not None


def test_collision_overlay_blocks_the_cell_ahead_and_forces_a_detour():
    motion = MotionSpec(forward_m=0.25, turn_deg=10.0, agent_radius=0.18)
    frame = _room_frame()
    grid = np.full(frame.shape, UNKNOWN, np.uint8)  # nothing known: straight line planned
    nav = MapNavigator(motion=motion)
    pose = Pose(1.0, 3.0, 0.0)
    before = nav.step(grid=grid, frame=frame, pose=pose, goal=(5.0, 3.0))
    assert before.action == Action.MOVE_FORWARD
    nav.notify_collision(frame=frame, pose=pose)
    ahead = frame.to_cell(1.0 + 0.18 + 0.1, 3.0)
    far = frame.to_cell(1.0 + 0.25 + 0.18 - 0.02, 3.0 + 0.15)  # the whole swept move, full width
    beyond = frame.to_cell(1.0 + 0.25 + 0.18 + 0.15, 3.0)
    assert nav.overlay[ahead] and nav.overlay[far] and not nav.overlay[beyond]
    assert not nav.overlay[frame.to_cell(1.0, 3.0)]  # never the agent's own cell
    after = nav.step(grid=grid, frame=frame, pose=pose, goal=(5.0, 3.0))
    assert after.status == "ok" and after.action != Action.MOVE_FORWARD
    nav.reset()
    assert nav.overlay is None


def test_path_follower_returns_none_when_off_path():
    path = np.stack([np.linspace(0, 2, 21), np.zeros(21)], axis=1)
    follower = PathFollower(path_xy=path, motion=MotionSpec())
    assert follower.action(pose=Pose(0.0, 0.0, 0.0)) == Action.MOVE_FORWARD
    assert follower.action(pose=Pose(0.0, 0.0, math.pi / 2)) == Action.TURN_RIGHT
    assert follower.action(pose=Pose(1.0, 3.0, 0.0)) is None


def test_visible_from_and_smooth_waypoint_cut_zigzags_but_not_walls():
    free = np.ones((20, 20), bool)
    free[5:15, 10] = False
    seen = visible_from(free=free, origin=(10, 2), cells=np.array([[10, 18], [1, 12], [10, 8]]))
    assert seen.tolist() == [False, True, True]
    zigzag = np.array([[0, 0], [1, 1], [0, 2], [1, 3], [0, 4], [1, 5], [0, 6]])
    assert smooth_waypoint(free=np.ones((4, 8), bool), path=zigzag, start=(0, 0), min_cells=2, max_cells=10) == (0, 6)
    path = astar(traversable=free, start=(10, 2), goal=(10, 18))
    wp = smooth_waypoint(free=free, path=path, start=(10, 2), min_cells=2, max_cells=40)
    assert visible_from(free=free, origin=(10, 2), cells=np.array([wp]))[0] and wp != (10, 18)


def test_controller_hysteresis_stops_left_right_dither():
    turn = math.radians(10)
    ctrl = WaypointController(turn_rad=turn)
    # A waypoint that shifts with each replan: at heading 0 it is at +5.5 deg (turn left), at
    # heading 10 deg it is at +4.5 deg (turn right): the plain rule would alternate forever.
    at = lambda deg: (math.cos(math.radians(deg)), math.sin(math.radians(deg)))  # noqa: E731
    assert ctrl(pose=Pose(0.0, 0.0, 0.0), target=at(5.5)) == Action.TURN_LEFT
    assert action_towards(pose=Pose(0.0, 0.0, turn), target=at(4.5), turn_rad=turn) == Action.TURN_RIGHT
    assert ctrl(pose=Pose(0.0, 0.0, turn), target=at(4.5)) == Action.MOVE_FORWARD
    # Far off the bearing it still turns, whatever it did before.
    assert ctrl(pose=Pose(0.0, 0.0, math.pi / 2), target=(1.0, 0.0)) == Action.TURN_RIGHT


def test_goal_in_an_unreachable_pocket_is_snapped_into_the_agents_component():
    frame = _room_frame()
    grid = np.full(frame.shape, FREE, np.uint8)
    grid[25:36, 25] = grid[25:36, 35] = grid[25, 25:36] = grid[35, 25:36] = OCCUPIED  # a closed box
    nav = MapNavigator(motion=MotionSpec(agent_radius=0.1))
    step = nav.step(grid=grid, frame=frame, pose=Pose(1.0, 1.0, 0.0), goal=(3.05, 2.75))  # inside, by its wall
    assert step.status == "ok"
    r, c = step.goal_cell
    assert not (25 <= r <= 35 and 25 <= c <= 35)  # outside the box, where the agent can get to


def test_trail_keeps_the_passage_the_agent_came_through_open():
    motion = MotionSpec(forward_m=0.25, turn_deg=10.0, agent_radius=0.18)
    frame = _room_frame()
    grid = np.full(frame.shape, FREE, np.uint8)
    grid[:, 29] = grid[:, 33] = OCCUPIED  # a corridor 3 cells wide: inflation (2 cells) closes it
    grid[0:20, 29] = FREE  # open below y = 2 m on the left side
    nav = MapNavigator(motion=motion)
    for y in np.arange(0.5, 3.01, 0.25):  # the agent walked up the corridor...
        nav.step(grid=grid, frame=frame, pose=Pose(3.15, float(y), math.pi / 2), goal=(3.15, 5.5))
    # ...so it can plan back down, although the processed map alone has no way out.
    back = nav.step(grid=grid, frame=frame, pose=Pose(3.15, 3.0, -math.pi / 2), goal=(1.0, 1.0))
    assert back.status == "ok"
    fresh = MapNavigator(motion=motion).step(
        grid=grid, frame=frame, pose=Pose(3.15, 3.0, -math.pi / 2), goal=(1.0, 1.0)
    )
    assert fresh.status == "no-path"
