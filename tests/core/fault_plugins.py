"""Test plugins for the executor tests, installed as a fake distribution so that spawned and Ray
worker processes (which rebuild their registry from entry points) find them.

``killer-policy`` kills its own worker process (SIGKILL, by its pid) at step 3 of its first
``kill_times`` episodes, counted across processes in a marker file. ``resuming-trainer`` saves a
checkpoint per step and, on its first attempt, kills its worker after step ``die_after``; the
retry must resume from that checkpoint.
"""

from __future__ import annotations

import os
import signal
import textwrap
from pathlib import Path

from core import hookimpl
from core.interfaces import Policy, Trainer
from core.testing.room_backend import BoxRoomBackend
from core.types import Action


def _bump(marker: Path) -> int:
    """Increase the count in ``marker``; return its value before."""
    count = int(marker.read_text()) if marker.exists() else 0
    marker.write_text(str(count + 1))
    return count


class KillerPolicy(Policy):
    id = "killer-policy"

    def __init__(self, *, marker: str, kill_times: int = 1) -> None:
        self.marker, self.kill_times = Path(marker), kill_times

    def reset(self, *, context, seed):
        self.t = 0

    def act(self, *, observation, info):
        self.t += 1
        if self.t == 3 and _bump(self.marker) < self.kill_times:
            os.kill(os.getpid(), signal.SIGKILL)  # the worker process dies mid-episode
        return int(Action.TURN_LEFT)


class ResumingTrainer(Trainer):
    id = "resuming-trainer"

    def __init__(self, *, steps: int = 4, die_after: int = -1, marker: str = "") -> None:
        self.steps, self.die_after, self.marker = steps, die_after, Path(marker) if marker else None

    def train(self, *, make_env, policy_options, reward, output_dir, seed):
        output_dir.mkdir(parents=True, exist_ok=True)
        done = sorted(int(p.stem.split("-")[1]) for p in output_dir.glob("step-*.ckpt"))
        start = done[-1] if done else 0
        log = output_dir / "starts.txt"
        log.write_text((log.read_text() if log.exists() else "") + f"{start} pid={os.getpid()}\n")
        env = make_env(rank=0)
        env.reset(seed=seed, options={"scene_id": "box/test-000"})
        for step in range(start + 1, self.steps + 1):
            env.step(int(Action.TURN_LEFT))
            (output_dir / f"step-{step}.ckpt").write_text(f"seed={seed} step={step}")
            if step == self.die_after and self.marker is not None and _bump(self.marker) == 0:
                os.kill(os.getpid(), signal.SIGKILL)
        env.close()
        final = output_dir / "final.ckpt"
        final.write_text(f"seed={seed} resumed_from={start}")
        return final


@hookimpl
def explore_register_backends(register):
    register(BoxRoomBackend)


@hookimpl
def explore_register_policies(register):
    register(KillerPolicy)


@hookimpl
def explore_register_trainers(register):
    register(ResumingTrainer)


def install_fake_distribution(site: Path) -> None:
    """A ``*.dist-info`` in ``site`` whose entry point loads this module (``site`` and this
    folder must be on the worker processes' path)."""
    site.mkdir(parents=True, exist_ok=True)
    info = site / "fault_plugins_dist-1.0.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fault-plugins-dist\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("[explore]\nfault-plugins = fault_plugins\n"))
