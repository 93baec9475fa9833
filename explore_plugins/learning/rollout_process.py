"""Overlapped rollouts collected in a forked child process (``overlap_in: process``).

With ``overlap: true`` the next rollout is collected while the learner updates on the current one.
Collected by a thread of the learner process, the two halves share one interpreter lock: every
torch op of the update releases and retakes it, and so does every op of the rollout's forward, so
each waits for the other's Python between ops. On 2 cores this cost the update 15-45 % of its
speed (docs/benchmarks.md, "Learning throughput"). A child process has its own interpreter:

- it is forked once, after the envs have been created and reset, so it inherits the vector env's
  pipes to its worker processes (the learner does not touch the envs again until it closes them,
  after the child has exited) and a copy of the trainer with the rollout code;
- the two rollout storages and the acting copy of the network live in shared memory: the child
  writes a rollout straight into the storage it is told to fill, and the learner copies new
  weights into the acting copy only between rollouts, as the thread version does;
- per rollout the child sends back only small things over a pipe: the finished episodes, the
  mean rewards, the bootstrap value, the last GRU state and its action sampler's state (which the
  learner keeps so that checkpoints hold it), or the error that stopped it.

The child runs the very same collection code (``LearningLoop._collect``) on the same sampler, so a
run is the same, number for number, whether it overlaps in a thread or in a process (tested).
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import signal
import traceback
from typing import Any

import torch

from core.errors import TrainingError


def fork_available() -> bool:
    """Whether this platform can fork (the child must inherit the envs' pipes)."""
    return "fork" in mp.get_all_start_methods()


class RolloutProcess:
    """Collects rollouts of ``actor`` in a forked child; see the module docstring.

    ``loop`` is the trainer (its ``_collect`` runs in the child), ``storages`` the storages the
    child may be asked to fill (in shared memory), ``carry`` and ``generator`` the collection state
    the child keeps from rollout to rollout.
    """

    def __init__(
        self,
        *,
        loop: Any,
        envs: Any,
        actor: torch.nn.Module,
        storages: list[Any],
        carry: Any,
        generator: torch.Generator,
        threads: int,
        priority: int | None,
    ) -> None:
        for storage in storages:
            storage.share_memory_()
        actor.share_memory()
        self.storages = storages
        ctx = mp.get_context("fork")
        self.stop = ctx.Event()
        self._conn, child_conn = ctx.Pipe()
        self._busy = False  # a rollout is being collected
        self.loop, self.envs, self.actor = loop, envs, actor
        self.carry, self.generator = carry, generator
        self.process = ctx.Process(
            target=self._serve,
            args=(child_conn, threads, priority),
            name="rollout-collector",
            daemon=True,
        )
        self.process.start()
        child_conn.close()

    # ------------------------------------------------------------------ the child's side

    def _serve(self, conn: Any, threads: int, priority: int | None) -> None:
        from explore_plugins.learning.training_loop import _Stopped
        from explore_plugins.learning.vec_env import set_priority

        self._conn.close()  # the learner's end
        # Ctrl-C reaches the whole process group: the learner handles it, stops this child
        # through ``stop`` and closes it; the child must not die halfway through a step.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        torch.set_num_threads(threads)
        if priority is not None:
            set_priority(priority)
        loop, envs, actor, carry, generator = self.loop, self.envs, self.actor, self.carry, self.generator
        while True:
            try:
                command = conn.recv()
            except (EOFError, OSError):  # the learner is gone
                return
            if command[0] == "close":
                return
            _, index, update, env_steps = command
            storage = self.storages[index]
            storage.step = 0  # slot 0 was seeded by the learner (carry_over / set_first)
            try:
                rollout = loop._collect(
                    envs=envs,
                    storage=storage,
                    net=actor,
                    generator=generator,
                    carry=carry,
                    update=update,
                    env_steps=env_steps,
                    stop=self.stop,
                )
            except _Stopped:
                conn.send(("stopped", None))
                continue
            except BaseException as error:  # sent to the learner, which raises it
                conn.send(("error", _picklable(error)))
                continue
            conn.send(
                (
                    "ok",
                    {
                        "rewards": rollout.rewards,
                        "episodes": rollout.episodes,
                        "next_value": rollout.next_value.numpy(),
                        "last_features": rollout.last_features.numpy(),
                        "generator": generator.get_state().numpy(),
                        "expert": None if carry.expert is None else carry.expert.numpy(),
                    },
                )
            )

    # ------------------------------------------------------------------ the learner's side

    def start(self, *, storage: Any, update: int, env_steps: int) -> _Ticket:
        """Begin filling ``storage`` (from its slot 0) with the rollout ``update`` collects."""
        if self._busy:
            raise RuntimeError("a rollout is already being collected")
        index = next(i for i, s in enumerate(self.storages) if s is storage)
        self._conn.send(("collect", index, update, env_steps))
        self._busy = True
        return _Ticket(collector=self, storage=storage)

    def _receive(self) -> tuple[str, Any]:
        try:
            status, payload = self._conn.recv()
        except (EOFError, OSError):
            self.process.join(timeout=5)
            raise TrainingError(
                f"the rollout process (pid {self.process.pid}) died (exit code {self.process.exitcode}) "
                "while collecting a rollout"
            ) from None
        finally:
            self._busy = False
        return status, payload

    def close(self) -> None:
        """Stop the child (after it answered the rollout it was collecting, if any)."""
        if self.process.is_alive():
            try:
                self._conn.send(("close",))
            except (BrokenPipeError, OSError):
                pass
            self.process.join(timeout=10)
            if self.process.is_alive():
                self.process.terminate()
                self.process.join()
        self._conn.close()


class _Ticket:
    """One rollout being collected: ``wait()`` for it, ``result()`` to read it (or raise its error)."""

    def __init__(self, *, collector: RolloutProcess, storage: Any) -> None:
        self.collector, self.storage = collector, storage
        self._reply: tuple[str, Any] | None = None

    def wait(self) -> None:
        if self._reply is None:
            self._reply = self.collector._receive()

    def result(self) -> Any:
        from explore_plugins.learning.training_loop import _Rollout, _Stopped

        self.wait()
        assert self._reply is not None
        status, payload = self._reply
        if status == "error":
            raise payload
        if status == "stopped":
            raise _Stopped
        self.collector.generator.set_state(torch.from_numpy(payload["generator"]))  # the learner's copy
        carry = self.collector.carry
        carry.expert = None if payload["expert"] is None else torch.from_numpy(payload["expert"])
        self.storage.step = self.storage.steps  # the child's count of filled slots
        return _Rollout(
            rewards=payload["rewards"],
            episodes=payload["episodes"],
            next_value=torch.from_numpy(payload["next_value"]),
            last_features=torch.from_numpy(payload["last_features"]),
        )


def _picklable(error: BaseException) -> BaseException:
    """``error`` itself if it survives pickling, else a TrainingError with its traceback."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:
        text = "".join(traceback.format_exception(error))
        return TrainingError(f"the rollout process failed:\n{text}")
