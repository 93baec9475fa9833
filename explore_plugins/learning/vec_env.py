"""Parallel environments for training: a gymnasium vector env over the runner's ``make_env``.

Each worker wraps its env in :class:`TrainingEnvWrapper`, which (1) shrinks ``info`` to a few
scalars before it crosses the process pipe (the full info carries the occupancy map, far too big
to pickle every step) and (2) optionally runs an expert policy *inside the worker*, where it can
see the episode context and full info, reporting its action as ``info["expert_action"]``.
Autoreset is gymnasium's SAME_STEP mode, so the observation after a final step is already the
next episode's first; the last step's info is in ``info["final_info"]``.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

from core.errors import ConfigError
from core.interfaces import Policy

# Scalars forwarded from the env's info dict (names from docs/contracts.md).
_SCALAR_INFO = ("step", "seen_area", "gt_seen_area")


class TrainingEnvWrapper(gymnasium.Wrapper):
    """Keeps ``info`` small and, given an expert, adds its action for the current observation."""

    def __init__(self, env: gymnasium.Env, *, expert: Policy | None = None, expert_seed: int = 0) -> None:
        super().__init__(env)
        self.expert = expert
        self._expert_seed = expert_seed
        self._episodes = 0
        self._return = 0.0

    def _small_info(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, Any]:
        small: dict[str, Any] = {k: float(info[k]) for k in _SCALAR_INFO if k in info}
        small["objects_visited"] = float(len(info.get("objects_visited", ())))
        small["landmarks_visited"] = float(len(info.get("landmarks_visited", ())))
        small["episode_return"] = self._return
        if self.expert is not None:
            small["expert_action"] = int(self.expert.act(observation=obs, info=info))
        return small

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._return = 0.0
        if self.expert is not None:
            context = getattr(self.env.unwrapped, "context", None)
            self.expert.reset(context=context, seed=self._expert_seed + self._episodes)
        self._episodes += 1
        return obs, self._small_info(obs, info)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        return obs, reward, terminated, truncated, self._small_info(obs, info)


def call_make_env(make_env: Callable[..., gymnasium.Env], *, rank: int) -> gymnasium.Env:
    """Call the runner's env factory, passing ``rank`` when it accepts one."""
    try:
        params = inspect.signature(make_env).parameters
    except (TypeError, ValueError):
        params = {}
    if "rank" in params or any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return make_env(rank=rank)
    return make_env()


class _WorkerFactory:
    """A picklable env factory for one worker (cloudpickle carries ``make_env`` itself)."""

    def __init__(
        self,
        *,
        make_env: Callable[..., gymnasium.Env],
        rank: int,
        expert_factory: Callable[[], Policy] | None,
        seed: int,
        priority: int | None = None,
    ) -> None:
        self.make_env, self.rank, self.expert_factory, self.seed = make_env, rank, expert_factory, seed
        self.priority = priority
        self._creator = os.getpid()  # vector envs also build a throw-away env in this process

    def __call__(self) -> gymnasium.Env:
        # One simulator per process: extra intra-op threads only fight the other workers.
        import torch

        torch.set_num_threads(1)
        if self.priority is not None and os.getpid() != self._creator:  # in a worker process only
            set_priority(self.priority)
        env = call_make_env(self.make_env, rank=self.rank)
        expert = self.expert_factory() if self.expert_factory is not None else None
        return TrainingEnvWrapper(env, expert=expert, expert_seed=self.seed * 1000 + self.rank * 100_000)


def set_priority(nice: int, *, thread_id: int = 0) -> None:
    """Set the nice value of this process (``thread_id`` 0) or of one of its threads (Linux: a
    native thread id); only ever lowered priority, so no privileges are needed. Best effort."""
    try:
        os.setpriority(os.PRIO_PROCESS, thread_id, min(19, nice))
    except (AttributeError, OSError):  # not on this platform, or not allowed: run as is
        pass


def lowered_priority(increment: int) -> int | None:
    """The nice value ``increment`` above this process's own (None for 0 or where unknown)."""
    if increment <= 0:
        return None
    try:
        return min(19, os.getpriority(os.PRIO_PROCESS, 0) + increment)
    except (AttributeError, OSError):
        return None


def make_vector_env(
    *,
    make_env: Callable[..., gymnasium.Env],
    num_envs: int,
    vectorization: str,
    seed: int,
    expert_factory: Callable[[], Policy] | None = None,
    num_workers: int = 2,
    worker_nice: int = 0,
) -> Any:
    """``num_envs`` wrapped envs: ``batched`` (``num_workers`` processes stepping several envs
    each, one shared-memory batch), ``async`` (one process each, shared memory) or ``sync``.
    ``worker_nice`` lowers the worker processes' scheduling priority by that much."""
    if num_envs < 1:
        raise ConfigError(f"trainer options: num_envs must be >= 1, got {num_envs}")
    priority = lowered_priority(worker_nice) if vectorization in ("batched", "async") else None
    fns = [
        _WorkerFactory(make_env=make_env, rank=i, expert_factory=expert_factory, seed=seed, priority=priority)
        for i in range(num_envs)
    ]
    if vectorization == "batched":
        from explore_plugins.learning.batched_vec_env import BatchedVectorEnv

        return BatchedVectorEnv(fns, num_workers=min(num_workers, num_envs))
    if vectorization == "async":
        return AsyncVectorEnv(fns, shared_memory=True, autoreset_mode=AutoresetMode.SAME_STEP)
    if vectorization == "sync":
        return SyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP)
    raise ConfigError(f"trainer options: vectorization must be 'batched', 'async' or 'sync', got {vectorization!r}")


def episode_ends(*, info: dict[str, Any], done: np.ndarray) -> list[dict[str, float]]:
    """Per finished episode, the final-step scalars (seen area, return...) from ``final_info``."""
    if not done.any() or "final_info" not in info:
        return []
    final = info["final_info"]
    rows = []
    for index in np.flatnonzero(done):
        row = {}
        for key, value in final.items():
            if key.startswith("_") or not isinstance(value, np.ndarray):
                continue
            mask = final.get(f"_{key}")
            if mask is None or bool(mask[index]):
                row[key] = float(value[index])
        rows.append(row)
    return rows


def expert_actions(*, info: dict[str, Any], num_envs: int) -> np.ndarray:
    """The worker experts' actions for the current observations (from ``info``)."""
    if "expert_action" not in info:
        raise ConfigError("imitation: the envs report no expert_action (expert policy missing)")
    return np.asarray(info["expert_action"], dtype=np.int64).reshape(num_envs)
