"""novelty: 1/sqrt(n) of the estimated position's grid cell, or the env's graph node."""

import math

import numpy as np
import pytest

from core.testing import make_context
from core.types import Pose, Transition
from explore_plugins.paradigms.novelty import NoveltyReward


def tr(x, y, *, cell=None, true=None):
    pose = Pose(x, y, 0.0)
    return Transition(
        step=1,
        action=0,
        collided=False,
        estimated_pose=pose,
        true_pose=true or pose,
        seen_area_before=0.0,
        seen_area_after=0.0,
        frame_cell_counts=np.zeros(0, np.int64),
        view=cell,
    )


def test_grid_cells_of_estimated_position_avd():
    reward = NoveltyReward()
    reward.reset(context=make_context(profile="avd-like"))  # 0.3 m cells, scale 0.1
    got = [
        reward(transition=tr(x, y, true=Pose(9.0, 9.0, 0.0)))
        for x, y in [(0.1, 0.1), (0.25, 0.05), (0.35, 0.1), (0.2, 0.2), (0.1, -0.1)]
    ]
    # cells: (0,0) (0,0) (0,1) (0,0) (-1,0) -- the true pose is ignored
    assert got == pytest.approx([0.1, 0.1 / math.sqrt(2), 0.1, 0.1 / math.sqrt(3), 0.1])


def test_mp3d_cells_are_half_a_metre_and_reset_forgets():
    reward = NoveltyReward()
    reward.reset(context=make_context(profile="mp3d-like"))
    assert reward(transition=tr(0.1, 0.1)) == pytest.approx(0.1)
    assert reward(transition=tr(0.45, 0.45)) == pytest.approx(0.1 / math.sqrt(2))  # same 0.5 m cell
    reward.reset(context=make_context(profile="mp3d-like"))
    assert reward(transition=tr(0.45, 0.45)) == pytest.approx(0.1)


def test_graph_node_from_transition_wins_over_position():
    reward = NoveltyReward(scale=1.0)
    reward.reset(context=make_context(profile="avd-like"))
    assert reward(transition=tr(0.0, 0.0, cell=(17, 0))) == 1.0
    assert reward(transition=tr(5.0, 5.0, cell=(17, 0))) == pytest.approx(1 / math.sqrt(2))
    assert reward(transition=tr(0.0, 0.0)) == 1.0  # grid cell (0, 0) is a different key space


def test_cell_width_option_is_used_instead_of_the_profile_cell():
    reward = NoveltyReward(scale=1.0, cell_width=1.0)
    reward.reset(context=make_context(profile="avd-like"))  # profile cell 0.3 m; the option wins
    assert reward(transition=tr(0.1, 0.1)) == 1.0
    assert reward(transition=tr(0.9, 0.9)) == pytest.approx(1 / math.sqrt(2))  # same 1 m cell
