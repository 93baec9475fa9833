"""Several envs per worker process, observations batched through shared memory.

gymnasium's AsyncVectorEnv runs one env per process, so on a 2-core machine a rollout with two
processes feeds the learner batches of 2, and the per-step policy forward (a few ms whatever the
batch) caps throughput. :class:`BatchedVectorEnv` runs ``num_workers`` processes that each step
``num_envs / num_workers`` envs one after the other and write their observations straight into
one shared-memory batch, so the learner's forward sees all ``num_envs`` at once. It speaks the
subset of gymnasium's ``VectorEnv`` API the trainers use, with the same SAME_STEP autoreset and
the same ``info`` layout (arrays with ``_key`` masks, ``final_info`` for finished episodes).
Env ``i`` is built with ``rank=i`` and reset with ``seed[i]`` wherever it lives.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector.utils import (
    CloudpickleWrapper,
    batch_space,
    create_shared_memory,
    read_from_shared_memory,
    write_to_shared_memory,
)

from core.errors import ConfigError, TrainingError


def split_envs(*, num_envs: int, num_workers: int) -> list[list[int]]:
    """Contiguous env indices of each worker, as even as possible (e.g. 5 over 2 -> [0,1,2],[3,4])."""
    if num_workers < 1 or num_envs < num_workers:
        raise ConfigError(
            f"trainer options: num_workers must be between 1 and num_envs ({num_envs}), got {num_workers}"
        )
    return [part.tolist() for part in np.array_split(np.arange(num_envs), num_workers)]


def merge_infos(infos: Sequence[dict[str, Any] | None], *, num_envs: int) -> dict[str, Any]:
    """Per-env info dicts (None = nothing) to gymnasium's vector layout: ``key`` array + ``_key`` mask."""
    merged: dict[str, Any] = {}
    for index, info in enumerate(infos):
        for key, value in (info or {}).items():
            if key not in merged:
                sample = np.asarray(value)
                merged[key] = np.zeros(num_envs, dtype=sample.dtype if sample.dtype != object else object)
                merged[f"_{key}"] = np.zeros(num_envs, dtype=bool)
            merged[key][index] = value
            merged[f"_{key}"][index] = True
    return merged


def _worker(*, pipe: Any, parent_pipe: Any, fns: CloudpickleWrapper, indices: list[int], shm: Any, space: Any) -> None:
    parent_pipe.close()
    envs: list[gymnasium.Env] = []
    try:
        envs = [fn() for fn in fns.fn]
        while True:
            command, data = pipe.recv()
            if command == "reset":
                infos = []
                for env, index, seed in zip(envs, indices, data):
                    obs, info = env.reset(seed=seed)
                    write_to_shared_memory(space, index, obs, shm)
                    infos.append(info)
                pipe.send(("ok", infos))
            elif command == "step":
                rewards, terms, truncs, infos, finals = [], [], [], [], []
                for env, index, action in zip(envs, indices, data):
                    obs, reward, terminated, truncated, info = env.step(action)
                    final = None
                    if terminated or truncated:  # SAME_STEP autoreset: the next episode's first obs
                        final = info
                        obs, info = env.reset()
                    write_to_shared_memory(space, index, obs, shm)
                    rewards.append(float(reward))
                    terms.append(bool(terminated))
                    truncs.append(bool(truncated))
                    infos.append(info)
                    finals.append(final)
                pipe.send(("ok", (rewards, terms, truncs, infos, finals)))
            elif command == "close":
                pipe.send(("ok", None))
                break
    except (KeyboardInterrupt, EOFError):
        pass
    except Exception:  # reported to the learner, which raises it with the worker's traceback
        pipe.send(("error", traceback.format_exc()))
    finally:
        for env in envs:
            env.close()
        pipe.close()


class BatchedVectorEnv:
    """``num_envs`` envs over ``num_workers`` processes; see the module docstring."""

    def __init__(
        self, env_fns: Sequence[Callable[[], gymnasium.Env]], *, num_workers: int, context: str | None = None
    ) -> None:
        self.num_envs = len(env_fns)
        self.groups = split_envs(num_envs=self.num_envs, num_workers=num_workers)
        # Spaces from a throw-away env in this process, as gymnasium's AsyncVectorEnv does.
        dummy = env_fns[0]()
        self.single_observation_space = dummy.observation_space
        self.single_action_space = dummy.action_space
        dummy.close()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        ctx = mp.get_context(context)
        self._shm = create_shared_memory(self.single_observation_space, n=self.num_envs, ctx=ctx)
        self._obs = read_from_shared_memory(self.single_observation_space, self._shm, n=self.num_envs)
        self._pipes, self._processes = [], []
        for group in self.groups:
            parent, child = ctx.Pipe()
            process = ctx.Process(
                target=_worker,
                kwargs=dict(
                    pipe=child,
                    parent_pipe=parent,
                    fns=CloudpickleWrapper([env_fns[i] for i in group]),
                    indices=group,
                    shm=self._shm,
                    space=self.single_observation_space,
                ),
                daemon=True,
            )
            process.start()
            child.close()
            self._pipes.append(parent)
            self._processes.append(process)
        self._closed = False
        self._owner = os.getpid()  # a forked rollout process steps these envs but never closes them

    def _gather(self) -> list[Any]:
        replies = []
        for pipe, process, group in zip(self._pipes, self._processes, self.groups):
            try:
                replies.append(pipe.recv())
            except (EOFError, ConnectionResetError):  # killed, or out of memory: no traceback to send
                exit_code = process.exitcode if os.getpid() == self._owner else None
                self.close(terminate=True)
                raise TrainingError(
                    f"the env worker of envs {group} (pid {process.pid}) died"
                    + ("" if exit_code is None else f" (exit code {exit_code})")
                    + " without a reply; its envs' last episodes are lost"
                ) from None
        for status, payload in replies:
            if status == "error":
                self.close(terminate=True)
                raise TrainingError(f"an env worker failed:\n{payload}")
        return [payload for _, payload in replies]

    def _copy_obs(self) -> dict[str, np.ndarray]:
        # A copy: the shared batch is overwritten by the next step while storage may still read it.
        return {key: np.array(value) for key, value in self._obs.items()}

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ConfigError(f"reset: {len(seeds)} seeds for {self.num_envs} envs")
        for pipe, group in zip(self._pipes, self.groups):
            pipe.send(("reset", [seeds[i] for i in group]))
        infos: list[dict[str, Any] | None] = [None] * self.num_envs
        for group, payload in zip(self.groups, self._gather()):
            for index, info in zip(group, payload):
                infos[index] = info
        return self._copy_obs(), merge_infos(infos, num_envs=self.num_envs)

    def step(self, actions: np.ndarray):
        actions = np.asarray(actions).reshape(self.num_envs)
        for pipe, group in zip(self._pipes, self.groups):
            pipe.send(("step", [actions[i].item() for i in group]))
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any] | None] = [None] * self.num_envs
        finals: list[dict[str, Any] | None] = [None] * self.num_envs
        for group, (rew, term, trunc, info, final) in zip(self.groups, self._gather()):
            rewards[group], terminated[group], truncated[group] = rew, term, trunc
            for slot, index in enumerate(group):
                infos[index], finals[index] = info[slot], final[slot]
        merged = merge_infos(infos, num_envs=self.num_envs)
        if any(final is not None for final in finals):
            merged["final_info"] = merge_infos(finals, num_envs=self.num_envs)
            merged["_final_info"] = np.array([final is not None for final in finals])
        return self._copy_obs(), rewards, terminated, truncated, merged

    def close(self, *, terminate: bool = False) -> None:
        if self._closed:
            return
        self._closed = True
        if os.getpid() != self._owner:  # a forked copy: the workers are the owner's to stop
            return
        for pipe, process in zip(self._pipes, self._processes):
            if not terminate and process.is_alive():
                try:
                    pipe.send(("close", None))
                    pipe.recv()
                except (BrokenPipeError, EOFError, OSError):
                    pass
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
                process.join()
            pipe.close()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.close(terminate=True)
