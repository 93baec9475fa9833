"""The heuristic baselines of paper Section 4.1: uniform random actions, always forward, and
forward-plus (forward; turn left after a collision). Each is a seeded Policy plugin.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from core import hookimpl
from core.interfaces import Policy
from core.types import NUM_ACTIONS, Action, EpisodeContext


class RandomActionsPolicy(Policy):
    """Uniformly random actions over move-forward, turn-left and turn-right."""

    id = "random-actions"
    description = "uniform random actions"

    def __init__(self) -> None:
        self._rng = np.random.default_rng(0)

    def reset(self, *, context: EpisodeContext, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, *, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return int(self._rng.integers(NUM_ACTIONS))


class ForwardActionPolicy(Policy):
    """Always move forward (it gets stuck at the first wall, as in the paper)."""

    id = "forward-action"
    description = "always move forward"

    def __init__(self) -> None:
        pass

    def reset(self, *, context: EpisodeContext, seed: int) -> None:
        pass

    def act(self, *, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return int(Action.MOVE_FORWARD)


class ForwardActionPlusPolicy(Policy):
    """Move forward; when the last action collided, turn left instead."""

    id = "forward-action-plus"
    description = "move forward, turn left after a collision"

    def __init__(self) -> None:
        pass

    def reset(self, *, context: EpisodeContext, seed: int) -> None:
        pass

    def act(self, *, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        collided = int(np.asarray(observation.get("collision", 0)).reshape(-1)[0]) if "collision" in observation else 0
        return int(Action.TURN_LEFT if collided else Action.MOVE_FORWARD)


@hookimpl
def explore_register_policies(register) -> None:
    register(RandomActionsPolicy)
    register(ForwardActionPolicy)
    register(ForwardActionPlusPolicy)
