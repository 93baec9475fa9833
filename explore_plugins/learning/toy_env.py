"""A tiny grid-world with the ExplorationEnv's observation and action spaces, for fast tests.

Trainers, checkpoints and the ``learned`` policy are tested on it (and a third-party trainer can
be too) without a simulator: an agent with four headings walks a walled ``size x size`` grid,
observes a small RGB view and egocentric visit maps shaped like the real env's, and is rewarded
1 for each cell it enters for the first time (a coverage reward). ``nan_reward_at`` makes one
step's reward NaN, to test the trainers' NaN guard.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from core.interfaces import Policy

# Heading k means facing _DIRS[k] = (d_row, d_col); turn-left is k+1 (counter-clockwise).
_DIRS = np.array([(0, 1), (1, 0), (0, -1), (-1, 0)])


class ToyExplorationEnv(gymnasium.Env):
    """Grid exploration with ``Dict(rgb, depth, fine_map, coarse_map, delta, collision)`` obs."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        *,
        size: int = 8,
        image_px: int = 16,
        map_px: int = 16,
        max_steps: int = 50,
        nan_reward_at: int | None = None,
    ) -> None:
        self.size, self.image_px, self.map_px, self.max_steps = size, image_px, map_px, max_steps
        self.nan_reward_at = nan_reward_at
        self.context = None
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (image_px, image_px, 3), np.uint8),
                "depth": spaces.Box(0.0, 10.0, (image_px, image_px, 1), np.float32),
                "fine_map": spaces.Box(0, 255, (map_px, map_px, 2), np.uint8),
                "coarse_map": spaces.Box(0, 255, (map_px, map_px, 2), np.uint8),
                "delta": spaces.Box(-np.inf, np.inf, (3,), np.float32),
                "collision": spaces.Discrete(2),
            }
        )
        self.action_space = spaces.Discrete(3)
        self.total_steps = 0

    def _obs(self, collided: bool) -> dict[str, Any]:
        row, col = self.pos
        ahead = self.pos + _DIRS[self.heading]
        blocked = not self._inside(ahead)
        # The view: colour encodes the cell ahead (or red for a wall) and whether it is visited.
        rgb = np.zeros((self.image_px, self.image_px, 3), np.uint8)
        rgb[..., 0] = 255 if blocked else 0
        if not blocked:
            rgb[..., 1] = 255 if self.visited[tuple(ahead)] else 60
            rgb[..., 2] = np.uint8(40 * self.heading)
        occupied = np.pad(np.zeros_like(self.visited), 1, constant_values=True)
        explored = np.pad(self.visited, 1, constant_values=True)
        stack = np.stack([occupied, explored], axis=-1).astype(np.uint8) * 255
        # Egocentric, heading up: rotate the padded global map so the agent faces "up".
        ego = np.ascontiguousarray(np.rot90(stack, k=(self.heading + 1) % 4))
        reps = -(-self.map_px // ego.shape[0])
        fine = np.kron(ego, np.ones((reps, reps, 1), np.uint8))[: self.map_px, : self.map_px]
        coarse = fine.copy()
        coarse[self.map_px // 2, self.map_px // 2, 0] = 128  # mark the agent so the maps differ
        depth = np.full((self.image_px, self.image_px, 1), 0.5 if blocked else 2.0, np.float32)
        del row, col
        return {
            "rgb": rgb,
            "depth": depth,
            "fine_map": fine,
            "coarse_map": coarse,
            "delta": np.zeros(3, np.float32),
            "collision": int(collided),
        }

    def _inside(self, cell: np.ndarray) -> bool:
        return bool(0 <= cell[0] < self.size and 0 <= cell[1] < self.size)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.pos = self.np_random.integers(0, self.size, size=2)
        self.heading = int(self.np_random.integers(0, 4))
        self.visited = np.zeros((self.size, self.size), bool)
        self.visited[tuple(self.pos)] = True
        self.t = 0
        return self._obs(False), self._info()

    def _info(self) -> dict[str, Any]:
        return {"step": self.t, "seen_area": float(self.visited.sum()), "gt_seen_area": float(self.visited.sum())}

    def step(self, action: Any):
        action = int(action)
        if action not in (0, 1, 2):
            raise ValueError(f"action must be 0, 1 or 2, got {action}")
        collided, reward = False, 0.0
        if action == 0:
            ahead = self.pos + _DIRS[self.heading]
            if self._inside(ahead):
                self.pos = ahead
                if not self.visited[tuple(ahead)]:
                    reward = 1.0
                    self.visited[tuple(ahead)] = True
            else:
                collided = True
        else:
            self.heading = (self.heading + (1 if action == 1 else -1)) % 4
        self.t += 1
        self.total_steps += 1
        if self.nan_reward_at is not None and self.total_steps == self.nan_reward_at:
            reward = float("nan")
        return self._obs(collided), reward, False, self.t >= self.max_steps, self._info()


class ToyForwardExpert(Policy):
    """An expert for the toy env: forward, and turn left right after a collision.

    It reads only the collision bit, so it needs no ground truth; it stands in for the oracles
    when testing the imitation trainer without a simulator.
    """

    id = "toy-forward-expert"
    description = "Forward; turn left after a collision (toy env only)."

    def reset(self, *, context: Any, seed: int) -> None:
        pass

    def act(self, *, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return 1 if int(np.asarray(observation["collision"]).reshape(-1)[0]) else 0
