"""The heuristic baselines pick the actions paper Section 4.1 says, seeded."""

from __future__ import annotations

import numpy as np

from core.plugins import get_registry
from core.types import Action
from explore_plugins.baselines.heuristic import ForwardActionPlusPolicy, ForwardActionPolicy, RandomActionsPolicy


def test_random_actions_uniform_and_seeded():
    a, b = RandomActionsPolicy(), RandomActionsPolicy()
    a.reset(context=None, seed=4)
    b.reset(context=None, seed=4)
    xs = [a.act(observation={}, info={}) for _ in range(3000)]
    assert xs == [b.act(observation={}, info={}) for _ in range(3000)]
    freq = np.bincount(xs, minlength=3) / len(xs)
    np.testing.assert_allclose(freq, 1 / 3, atol=0.04)
    b.reset(context=None, seed=5)
    assert xs[:50] != [b.act(observation={}, info={}) for _ in range(50)]


def test_forward_and_forward_plus():
    assert ForwardActionPolicy().act(observation={"collision": 1}, info={}) == Action.MOVE_FORWARD
    p = ForwardActionPlusPolicy()
    assert p.act(observation={"collision": 0}, info={}) == Action.MOVE_FORWARD
    assert p.act(observation={"collision": 1}, info={}) == Action.TURN_LEFT
    assert p.act(observation={"collision": np.array([1])}, info={}) == Action.TURN_LEFT


def test_heuristics_registered():
    reg = get_registry()
    for cls in (RandomActionsPolicy, ForwardActionPolicy, ForwardActionPlusPolicy):
        assert reg.get("policy", cls.id) is cls
