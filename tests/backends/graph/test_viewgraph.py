"""ViewGraph: the forward rule, turns, components and snapping on hand-made graphs."""

import math

import numpy as np
import pytest

from backends.graph.viewgraph import ViewGraph, regular_headings
from core.errors import SceneLoadError


def star_graph():
    # node 0 at the origin; 1 due east (0 deg); 2 at bearing 40 deg; 3 at bearing 200 deg.
    pos = np.array(
        [
            [0.0, 0.0],
            [0.3, 0.0],
            [0.3 * math.cos(math.radians(40)), 0.3 * math.sin(math.radians(40))],
            [0.3 * math.cos(math.radians(200)), 0.3 * math.sin(math.radians(200))],
        ]
    )
    return ViewGraph(pos, regular_headings(num_nodes=4, num_headings=12), np.array([[0, 1], [0, 2], [3, 0]]))


def test_forward_picks_best_aligned_neighbour_within_cone():
    nxt, arrive = star_graph().forward_table(cone_deg=30.0)
    assert nxt[0, 0] == 1  # heading 0: east node, 0 deg off
    assert nxt[0, 1] == 2  # heading 30: node at 40 deg (10 off) beats east (30 off)
    assert nxt[0, 2] == 2  # heading 60: 20 deg off
    assert nxt[0, 3] == -1  # heading 90: best is 50 deg off -> refused
    assert nxt[0, 6] == 3  # heading 180: node at 200 deg, 20 off
    assert nxt[0, 9] == -1  # heading 270: nothing near
    assert (arrive[0][nxt[0] >= 0] == np.flatnonzero(nxt[0] >= 0)).all()  # same heading on arrival


def test_cone_width_changes_the_rule():
    nxt, _ = star_graph().forward_table(cone_deg=55.0)
    assert nxt[0, 3] == 2  # 50 deg off now accepted


def test_turn_table_wraps():
    left, right = star_graph().turn_table()
    assert left[11] == 0 and right[0] == 11 and left[3] == 4 and right[3] == 2


def test_largest_component_keeps_bigger_part_and_remaps_edges():
    pos = np.array([[0, 0], [0.3, 0], [0.6, 0], [5, 5], [5.3, 5]], float)
    g = ViewGraph(pos, regular_headings(num_nodes=5, num_headings=12), np.array([[0, 1], [1, 2], [3, 4]]))
    assert g.components()[0] == 2
    kept_graph, kept = g.largest_component()
    assert kept.tolist() == [0, 1, 2]
    assert kept_graph.edges.tolist() == [[0, 1], [1, 2]]


def test_nearest_view_snaps_position_and_heading():
    g = star_graph()
    assert g.nearest_view(x=0.28, y=0.02, heading=math.radians(95)) == (1, 3)
    assert g.nearest_view(x=0.0, y=0.0, heading=math.radians(-31)) == (0, 11)


def test_edges_are_canonical_and_validated():
    g = ViewGraph(
        np.zeros((2, 2)) + [[0, 0], [1, 0]], regular_headings(num_nodes=2, num_headings=12), np.array([[1, 0], [0, 1]])
    )
    assert g.edges.tolist() == [[0, 1]]
    with pytest.raises(SceneLoadError, match="edges"):
        ViewGraph(np.zeros((2, 2)), regular_headings(num_nodes=2, num_headings=12), np.array([[0, 5]]))
    with pytest.raises(SceneLoadError, match="view_headings"):
        ViewGraph(np.zeros((2, 2)), np.zeros((3, 12)), np.zeros((0, 2)))
