"""Overlapped rollouts in a forked process (``overlap_in: process``): the same run as the thread
version number for number, and the failures a child process adds (it dies, an env worker fails,
the budget ends while it collects) each end in a clear error or a clean stop, with no process
left behind."""

import multiprocessing
import os
from pathlib import Path

import pytest
import torch

from core.errors import ConfigError, TrainingError
from explore_plugins.learning.checkpoint import latest_checkpoint, read_checkpoint
from explore_plugins.learning.ppo import PPOTrainer, _PPOLoop
from explore_plugins.learning.rollout import RolloutStorage
from explore_plugins.learning.rollout_process import fork_available
from explore_plugins.learning.toy_env import ToyExplorationEnv

TINY = {"feature_dim": 16, "fused_dim": 32, "embed_dim": 8, "hidden_dim": 32, "head_dim": 16}

pytestmark = pytest.mark.skipif(not fork_available(), reason="overlap_in process needs fork")


def _trainer(**overrides):
    options = dict(
        total_steps=160,
        num_envs=4,
        vectorization="batched",
        num_workers=2,
        rollout_length=20,
        ppo_epochs=2,
        checkpoint_every=2,
        lr=1e-3,
        overlap=True,
    )
    options.update(overrides)
    return PPOTrainer(**options)


def _train(trainer, output_dir, *, make_env=ToyExplorationEnv, seed=0):
    return trainer.train(make_env=make_env, policy_options=TINY, reward=None, output_dir=output_dir, seed=seed)


_CHILDREN_BEFORE: set[int] = set()


@pytest.fixture(autouse=True)
def _children_before():
    """The processes this test's worker had already (other tests' pools): not this test's."""
    _CHILDREN_BEFORE.clear()
    _CHILDREN_BEFORE.update(p.pid for p in multiprocessing.active_children() if p.pid)


def _no_children_left():
    """No process started by this test (rollout process, env workers) is still alive."""
    return [p for p in multiprocessing.active_children() if p.is_alive() and p.pid not in _CHILDREN_BEFORE] == []


@pytest.mark.parametrize("vectorization", ["batched", "async"])
def test_a_process_overlapped_run_is_the_thread_overlapped_run_number_for_number(tmp_path, vectorization):
    runs = {}
    for where in ("thread", "process"):
        trainer = _trainer(overlap_in=where, vectorization=vectorization)
        payload = read_checkpoint(path=_train(trainer, tmp_path / where))
        runs[where] = (payload, trainer.last_loop.last_logs)
    (thread, thread_logs), (process, process_logs) = runs["thread"], runs["process"]
    assert process["update"] == thread["update"] == 2 and process["env_steps"] == 160
    for name, tensor in thread["model"].items():
        assert torch.equal(tensor, process["model"][name]), name
    # The child's action sampler state comes back to the learner and into the checkpoint.
    assert torch.equal(thread["actor_rng"], process["actor_rng"])
    assert not torch.equal(process["actor_rng"], torch.Generator().manual_seed(1).get_state())
    losses = {k: v for k, v in thread_logs.items() if k.startswith("loss/")}
    assert losses == {k: v for k, v in process_logs.items() if k.startswith("loss/")}
    assert _no_children_left()


def test_a_resumed_process_run_continues_the_run_it_interrupted(tmp_path):
    whole = read_checkpoint(path=_train(_trainer(total_steps=320, overlap_in="process"), tmp_path / "whole"))
    _train(_trainer(total_steps=160, overlap_in="process"), tmp_path / "split")
    resumed = read_checkpoint(path=_train(_trainer(total_steps=320, overlap_in="process"), tmp_path / "split"))
    assert resumed["update"] == whole["update"] == 4
    # A resumed run reseeds its fresh envs (trainer design), so weights differ, but the run goes
    # on from the saved state: update counter, optimiser steps, and the saved sampler.
    assert float(resumed["optimizer"]["state"][0]["step"]) == 4 * 2 * 2
    assert _no_children_left()


def test_a_rollout_process_that_dies_is_a_training_error_naming_it(tmp_path, monkeypatch):
    learner = os.getpid()
    collect = _PPOLoop._collect

    def dying_collect(self, **kwargs):
        if os.getpid() != learner and kwargs["update"] >= 1:
            os._exit(3)  # as if killed: no reply, the pipe closes
        return collect(self, **kwargs)

    monkeypatch.setattr(_PPOLoop, "_collect", dying_collect)
    with pytest.raises(TrainingError, match=r"rollout process \(pid \d+\) died \(exit code 3\)"):
        _train(_trainer(overlap_in="process"), tmp_path)
    assert _no_children_left()


class _FailingEnv(ToyExplorationEnv):
    def step(self, action):
        if self.total_steps >= 45:
            raise RuntimeError("simulated simulator crash")
        return super().step(action)


def test_an_env_worker_failure_reaches_the_learner_and_the_run_resumes(tmp_path):
    with pytest.raises(TrainingError, match=r"an env worker failed(.|\n)*simulated simulator crash"):
        _train(_trainer(total_steps=400, overlap_in="process"), tmp_path, make_env=_FailingEnv)
    assert _no_children_left()
    saved = read_checkpoint(path=latest_checkpoint(output_dir=tmp_path))
    assert saved["update"] == 2  # two rollouts of 20 steps, then the third failed at step 45
    path = _train(_trainer(total_steps=400, overlap_in="process"), tmp_path)
    assert read_checkpoint(path=path)["update"] == 5


def test_a_budget_that_ends_mid_rollout_stops_the_child_cleanly(tmp_path):
    trainer = _trainer(total_steps=10_000_000, time_budget_minutes=0.05, overlap_in="process")
    payload = read_checkpoint(path=_train(trainer, tmp_path))
    assert 1 <= payload["update"] and payload["env_steps"] == payload["update"] * 80
    assert _no_children_left()


def test_overlap_in_process_refuses_what_it_cannot_do():
    with pytest.raises(ConfigError, match="overlap_in: 'process' needs vectorization 'batched' or 'async'"):
        PPOTrainer(vectorization="sync", overlap_in="process")
    with pytest.raises(ConfigError, match="overlap_in.*one of"):
        PPOTrainer(overlap_in="gpu")


def test_storage_moves_to_shared_memory_only_with_its_image_buffers():
    storage = RolloutStorage(steps=3, num_envs=2, obs_shapes={"rgb": (4, 4, 3)}, hidden_dim=5)
    with pytest.raises(RuntimeError, match="put_images once first"):
        storage.share_memory_()
    storage.put_images(t=0, images={"rgb": torch.zeros(2, 3, 4, 4).contiguous(memory_format=torch.channels_last)})
    storage.share_memory_()
    assert storage.images["rgb"].is_shared() and storage.rewards.is_shared() and storage.obs["rgb"].is_shared()
    assert storage.images["rgb"][0].is_contiguous(memory_format=torch.channels_last)


def test_the_auto_default_collects_in_a_process_for_worker_envs_only():
    from explore_plugins.learning.training_loop import _overlap_in_process

    assert _overlap_in_process(PPOTrainer(vectorization="batched").config)
    assert not _overlap_in_process(PPOTrainer(vectorization="sync").config)
    assert not _overlap_in_process(PPOTrainer(vectorization="batched", overlap_in="thread").config)


def test_the_cpu_experiment_file_overlaps_in_a_process():
    import yaml

    root = Path(__file__).resolve().parents[3]
    spec = yaml.safe_load((root / "experiments" / "ppo_smooth_coverage_cpu.yaml").read_text())
    options = spec["methods"][0]["trainer"]["options"]
    config = PPOTrainer(**options).config
    assert config.overlap and config.vectorization == "batched" and config.rollout_nice == 5
    from explore_plugins.learning.training_loop import _overlap_in_process

    assert _overlap_in_process(config)


def test_the_child_is_forked_before_the_tensorboard_writer_thread_starts(tmp_path, monkeypatch):
    import threading

    from explore_plugins.learning import rollout_process

    seen = []
    original = rollout_process.RolloutProcess.__init__

    def recording_init(self, **kwargs):
        seen.append(sorted(type(t).__name__ for t in threading.enumerate()))
        original(self, **kwargs)

    monkeypatch.setattr(rollout_process.RolloutProcess, "__init__", recording_init)
    _train(_trainer(total_steps=80, overlap_in="process"), tmp_path)
    assert len(seen) == 1 and "_AsyncWriterThread" not in seen[0]
    assert (tmp_path / "tensorboard").is_dir() and any((tmp_path / "tensorboard").iterdir())


def test_an_env_worker_killed_by_its_pid_is_a_training_error_naming_it(tmp_path, monkeypatch):
    import signal

    learner = os.getpid()
    collect = _PPOLoop._collect

    def killing_collect(self, **kwargs):
        if os.getpid() != learner and kwargs["update"] >= 1:
            os.kill(kwargs["envs"]._processes[1].pid, signal.SIGKILL)  # from the rollout process
        return collect(self, **kwargs)

    monkeypatch.setattr(_PPOLoop, "_collect", killing_collect)
    with pytest.raises(TrainingError, match=r"env worker of envs \[2, 3\] \(pid \d+\) died without a reply"):
        _train(_trainer(overlap_in="process"), tmp_path)
    assert _no_children_left()
