"""NavGrid: cell conversions and geodesics against hand-computed answers."""

import math

import numpy as np
import pytest

from core.navgrid import NavGrid


def corridor_with_wall():
    t = np.ones((10, 20), bool)
    t[:8, 10] = False  # a wall with a gap at rows 8-9
    return NavGrid(traversable=t, origin=(0.0, 0.0), cell_size=0.1)


def test_world_cell_round_trip():
    g = corridor_with_wall()
    assert g.world_to_cell(0.05, 0.05) == (0, 0)
    assert g.world_to_cell(1.95, 0.25) == (2, 19)
    assert g.cell_to_world(2, 19) == pytest.approx((1.95, 0.25))


def test_straight_geodesic_is_euclidean():
    g = NavGrid(traversable=np.ones((5, 30), bool), origin=(0.0, 0.0), cell_size=0.1)
    assert g.geodesic_distance((0.05, 0.25), (2.95, 0.25)) == pytest.approx(2.9, rel=1e-6)


def test_geodesic_goes_around_wall():
    g = corridor_with_wall()
    d = g.geodesic_distance((0.05, 0.05), (1.95, 0.05))
    assert d > 1.9 + 0.5  # must detour through the gap
    path = g.shortest_path((0.05, 0.05), (1.95, 0.05))
    rows = [g.world_to_cell(x, y)[0] for x, y in path]
    assert max(rows) >= 8
    assert all(g.is_traversable(x, y) for x, y in path)


def test_unreachable_is_inf_and_empty_path():
    t = np.ones((5, 10), bool)
    t[:, 5] = False
    g = NavGrid(traversable=t, origin=(0.0, 0.0), cell_size=0.1)
    assert math.isinf(g.geodesic_distance((0.05, 0.05), (0.95, 0.05)))
    assert g.shortest_path((0.05, 0.05), (0.95, 0.05)) == []
    assert g.reachable_area(0.05, 0.05) == pytest.approx(25 * 0.01)
