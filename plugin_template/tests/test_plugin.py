"""The template's own tests: the reward is *registered* (not just importable) and conforms."""

from dataclasses import replace

import numpy as np
import pytest
from explore_plugin_example.first_sight import FirstSightReward

from core.plugins import get_registry
from core.testing import make_transitions, parametrize_with_checks


def test_reward_is_registered_by_this_distribution():
    registry = get_registry(refresh=True)
    assert registry.get("reward", "example-first-sight") is FirstSightReward
    entry = registry.entry("reward", "example-first-sight")
    assert entry.distribution == "explore-plugin-example"
    assert entry.status == "ok"


@parametrize_with_checks([FirstSightReward, (FirstSightReward, {"scale": 1.0, "min_cells": 1})])
def test_conformance(plugin, check):
    check(plugin)


def test_reward_values():
    base = make_transitions(count=1, seed=0)[0]
    reward = FirstSightReward(scale=0.5, min_cells=4)
    new_half = replace(base, frame_cell_counts=np.array([1, 1, 3, 7]))
    assert reward(transition=new_half) == pytest.approx(0.25)
    assert reward(transition=replace(base, frame_cell_counts=np.array([1, 1, 1]))) == 0.0  # too few cells
    assert reward(transition=replace(base, frame_cell_counts=np.array([2, 2, 2, 2]))) == 0.0


def test_options_are_checked():
    with pytest.raises(ValueError, match="scale should be >= 0"):
        FirstSightReward(scale=-1.0)


COPYCAT = """
from core import hookimpl
from explore_plugin_example.first_sight import FirstSightReward


class CopycatReward(FirstSightReward):
    id = "copycat-first-sight"


@hookimpl
def explore_register_rewards(register):
    register(CopycatReward)
"""


def test_a_throw_away_distribution_from_the_make_distribution_fixture(make_distribution):
    """``make_distribution`` (core.testing's pytest plugin, active with no conftest) writes a
    distribution that the registry finds like a pip-installed one, beside this one."""
    from core.plugins import Registry, get_plugin_manager

    module = make_distribution("copycat", COPYCAT, version="2.0")
    registry = Registry(get_plugin_manager(builtins=False))
    entry = registry.entry("reward", "copycat-first-sight")
    assert (entry.distribution, entry.version, entry.status) == ("copycat", "2.0", "ok")
    assert registry.get("reward", "copycat-first-sight").__module__ == module
    assert registry.get("reward", "example-first-sight") is FirstSightReward
