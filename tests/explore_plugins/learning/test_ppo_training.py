"""PPO end to end on the toy grid env: a 2,000-step run, checkpoint reload, interrupt + resume,
bad checkpoints and the NaN guard."""

import functools

import numpy as np
import pytest
import torch

from core.errors import CheckpointError, TrainingError
from explore_plugins.learning.checkpoint import latest_checkpoint, read_checkpoint
from explore_plugins.learning.learned_policy import ImitationLandmarksPolicy, LearnedPolicy
from explore_plugins.learning.ppo import PPOTrainer
from explore_plugins.learning.toy_env import ToyExplorationEnv

TINY = {"feature_dim": 16, "fused_dim": 32, "embed_dim": 8, "hidden_dim": 32, "head_dim": 16}


def _trainer(**overrides):
    options = dict(
        total_steps=2000,
        num_envs=2,
        vectorization="sync",
        rollout_length=20,
        ppo_epochs=2,
        checkpoint_every=10,
        lr=1e-3,
    )
    options.update(overrides)
    return PPOTrainer(**options)


@pytest.mark.slow  # 72 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_two_thousand_step_run_writes_a_checkpoint_a_learned_policy_loads(tmp_path):
    trainer = _trainer()
    path = trainer.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=3)
    payload = read_checkpoint(path=path)
    assert payload["update"] == 50 and payload["env_steps"] == 2000
    assert path == latest_checkpoint(output_dir=tmp_path)
    assert (tmp_path / "tensorboard").is_dir() and any((tmp_path / "tensorboard").iterdir())
    logs = trainer.last_loop.last_logs
    assert np.isfinite(logs["loss/value_loss"]) and logs["perf/steps_per_s"] > 0

    policy = LearnedPolicy(checkpoint=path, **TINY)  # architecture options may be repeated
    env = ToyExplorationEnv()
    actions = []
    for _run in range(2):
        obs, info = env.reset(seed=11)
        policy.reset(context=None, seed=5)
        episode = []
        for _ in range(30):
            action = policy.act(observation=obs, info=info)
            assert action in (0, 1, 2)
            episode.append(action)
            obs, _, _, _, info = env.step(action)
        actions.append(episode)
    assert actions[0] == actions[1]  # seeded sampling is reproducible
    with pytest.raises(CheckpointError, match="hidden_dim: option says 64, checkpoint has 32"):
        LearnedPolicy(checkpoint=path, hidden_dim=64)
    with pytest.raises(CheckpointError, match="trained by 'ppo'.*imitation trainer on 'oracle-landmarks'"):
        ImitationLandmarksPolicy(checkpoint=path)


class _CrashingEnv(ToyExplorationEnv):
    """Simulates an interrupted run: raises after ``crash_at`` steps."""

    def __init__(self, *, crash_at: int) -> None:
        super().__init__()
        self.crash_at = crash_at

    def step(self, action):
        if self.total_steps >= self.crash_at:
            raise KeyboardInterrupt("simulated interruption")
        return super().step(action)


@pytest.mark.slow  # 34 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_interrupted_run_resumes_update_counter_and_optimiser_state(tmp_path):
    trainer = _trainer(total_steps=1200, checkpoint_every=5)
    with pytest.raises(KeyboardInterrupt):
        # each env crashes at its 331st step: updates 16 (320 steps/env) ran, 15 was the last saved
        trainer.train(
            make_env=functools.partial(_CrashingEnv, crash_at=330),
            policy_options=TINY,
            reward=None,
            output_dir=tmp_path,
            seed=0,
        )
    first = latest_checkpoint(output_dir=tmp_path)
    saved = read_checkpoint(path=first)
    assert saved["update"] == 15 and saved["env_steps"] == 600
    adam_steps = saved["optimizer"]["state"][0]["step"]
    assert float(adam_steps) == 15 * 2 * 2  # updates x epochs x mini-batches

    resumed = _trainer(total_steps=1200, checkpoint_every=5)
    path = resumed.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=0)
    assert resumed.last_loop.resumed_from == first
    final = read_checkpoint(path=path)
    assert final["update"] == 30 and final["env_steps"] == 1200
    assert float(final["optimizer"]["state"][0]["step"]) == 30 * 2 * 2
    # Adam moments carried over: they are not those of a fresh optimiser started at update 15
    assert not torch.equal(final["optimizer"]["state"][0]["exp_avg"], saved["optimizer"]["state"][0]["exp_avg"])

    # a resumed run that is already done returns at once without training
    again = _trainer(total_steps=1200)
    assert (
        again.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=0) == path
    )


def test_resume_into_other_architecture_names_the_mismatch(tmp_path):
    _trainer(total_steps=80).train(
        make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=0
    )
    other = dict(TINY, hidden_dim=48)
    with pytest.raises(CheckpointError, match=r"another architecture: hidden_dim: checkpoint has 32, expected 48"):
        _trainer(total_steps=160).train(
            make_env=ToyExplorationEnv, policy_options=other, reward=None, output_dir=tmp_path, seed=0
        )


def test_corrupt_or_foreign_checkpoint_is_a_checkpoint_error(tmp_path):
    _trainer(total_steps=40, checkpoint_every=1).train(
        make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=0
    )
    path = latest_checkpoint(output_dir=tmp_path)
    path.write_bytes(path.read_bytes()[:200])  # truncated
    with pytest.raises(CheckpointError, match=r"ckpt-000001.pt: corrupt"):
        LearnedPolicy(checkpoint=path)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="not an ExploreBench learning checkpoint"):
        LearnedPolicy(checkpoint=foreign)
    with pytest.raises(CheckpointError, match="no such file"):
        LearnedPolicy(checkpoint=tmp_path / "missing.pt")


@pytest.mark.slow  # 10 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_nan_loss_stops_training_naming_step_and_tensor_and_keeps_last_checkpoint(tmp_path):
    trainer = _trainer(total_steps=2000, checkpoint_every=2)
    # the NaN reward arrives at env step 130 of one env, i.e. during update 6 (steps 120..139)
    with pytest.raises(TrainingError, match=r"non-finite env reward .*nan.* at env step 2\d\d \(update 6\)"):
        trainer.train(
            make_env=functools.partial(ToyExplorationEnv, nan_reward_at=130),
            policy_options=TINY,
            reward=None,
            output_dir=tmp_path,
            seed=0,
        )
    last = latest_checkpoint(output_dir=tmp_path)
    assert read_checkpoint(path=last)["update"] == 6
    LearnedPolicy(checkpoint=last)  # the last good checkpoint still loads


def test_nan_in_a_loss_term_is_named(tmp_path):
    trainer = _trainer(total_steps=200)
    from explore_plugins.learning import ppo

    original = ppo.ppo_loss

    def poisoned(**kwargs):
        terms = original(**kwargs)
        terms["value_loss"] = terms["value_loss"] * float("nan")
        return terms

    ppo.ppo_loss = poisoned
    try:
        with pytest.raises(TrainingError, match=r"non-finite value_loss .* at update 0, env step 40"):
            trainer.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=0)
    finally:
        ppo.ppo_loss = original
    assert latest_checkpoint(output_dir=tmp_path) is None


@pytest.mark.slow  # 44 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_async_processes_train_and_are_deterministic_in_the_seed(tmp_path):
    paths = []
    for run in range(2):
        trainer = _trainer(total_steps=160, vectorization="async")
        paths.append(
            trainer.train(
                make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path / f"run{run}", seed=7
            )
        )
    a, b = (read_checkpoint(path=p)["model"] for p in paths)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_curiosity_is_computed_on_gru_states_trained_online_and_checkpointed(tmp_path):
    from explore_plugins.paradigms.curiosity import CuriosityReward

    reward = CuriosityReward(feature_dim=TINY["hidden_dim"], scale=1.0, lr=1e-3)
    before = {k: v.clone() for k, v in reward.model.state_dict().items()}
    trainer = _trainer(total_steps=200, checkpoint_every=5)
    path = trainer.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=reward, output_dir=tmp_path, seed=0)
    logs = trainer.last_loop.last_logs
    assert logs["rollout/batch_reward"] > 0 and np.isfinite(logs["reward/curiosity_loss"])
    after = reward.model.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)  # F learned online
    saved = read_checkpoint(path=path)["reward_state"]
    assert all(torch.equal(saved["model"][k], after[k]) for k in after)


def test_ppo_starts_from_an_imitation_checkpoint(tmp_path):
    from core.errors import ConfigError
    from explore_plugins.learning.imitation import ImitationTrainer
    from explore_plugins.learning.toy_env import ToyForwardExpert

    imitation = ImitationTrainer(expert=ToyForwardExpert, total_steps=200, num_envs=2, vectorization="sync",
                                 rollout_length=20, lr=2e-3, checkpoint_every=5)  # fmt: skip
    cloned = imitation.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None,
                             output_dir=tmp_path / "imitation", seed=1)  # fmt: skip
    start = read_checkpoint(path=cloned)["model"]
    # lr 1e-9: one Adam step moves each weight by ~1e-9, so the PPO weights are the imitation's.
    ppo = _trainer(total_steps=40, lr=1e-9, init_checkpoint=str(tmp_path / "imitation"))  # a folder: its latest
    path = ppo.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path / "ppo", seed=2)
    payload = read_checkpoint(path=path)
    assert payload["initialised_from"] == str(cloned) and payload["env_steps"] == 40
    for name, tensor in payload["model"].items():
        torch.testing.assert_close(tensor.float(), start[name].float(), atol=1e-6, rtol=0)
    fresh = _trainer(total_steps=40, lr=1e-9).train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None,
                                                    output_dir=tmp_path / "fresh", seed=2)  # fmt: skip
    assert not torch.allclose(read_checkpoint(path=fresh)["model"]["actor.0.weight"], start["actor.0.weight"])

    with pytest.raises(CheckpointError, match="another architecture"):
        _trainer(total_steps=40, init_checkpoint=str(cloned)).train(
            make_env=ToyExplorationEnv, policy_options={**TINY, "hidden_dim": 48}, reward=None,
            output_dir=tmp_path / "other", seed=2)  # fmt: skip
    with pytest.raises(ConfigError, match="init_checkpoint: no file or folder"):
        _trainer(total_steps=40, init_checkpoint=str(tmp_path / "nowhere")).train(
            make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path / "x", seed=2)  # fmt: skip


def _losses_after(tmp_path, **overrides):
    trainer = _trainer(total_steps=160, **overrides)
    path = trainer.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=0)
    logs = trainer.last_loop.last_logs
    weights = read_checkpoint(path=path)["model"]
    return {k: v for k, v in logs.items() if k.startswith("loss/")}, sum(
        float(t.double().abs().sum()) for t in weights.values()
    )


def test_same_seed_gives_the_losses_of_the_code_before_the_throughput_work(tmp_path):
    # Known answer: the final update's losses of this 160-step seeded run, recorded with the
    # trainer as it was before prepared images were kept in the rollout and the identity pool was
    # skipped (main 20886b9). Those changes must not move PPO's numbers, and neither may the
    # later ones: fused Adam, the hand-written GRU backward of the update (gru_sequence).
    losses, weight_sum = _losses_after(tmp_path)
    assert losses["loss/policy_loss"] == pytest.approx(-0.0025996267795562744, rel=1e-4)
    assert losses["loss/value_loss"] == pytest.approx(0.6520347595214844, rel=1e-5)
    assert losses["loss/entropy"] == pytest.approx(1.0975093841552734, rel=1e-6)
    assert losses["loss/grad_norm"] == pytest.approx(1.461870789527893, rel=1e-5)
    assert weight_sum == pytest.approx(6004.349558938173, rel=1e-7)


@pytest.mark.slow
def test_overlapped_rollouts_train_the_same_steps_deterministically(tmp_path):
    first, w1 = _losses_after(tmp_path / "a", overlap=True)
    second, w2 = _losses_after(tmp_path / "b", overlap=True)
    assert first == second and w1 == w2  # the prefetch thread does not make runs irreproducible
    strict, w3 = _losses_after(tmp_path / "c")
    assert w1 != w3  # rollouts after the first come from the policy one update behind
    payload = read_checkpoint(path=latest_checkpoint(output_dir=tmp_path / "a"))
    assert payload["update"] == 4 and payload["env_steps"] == 160  # 4 rollouts of 20 steps x 2 envs
    assert float(payload["optimizer"]["state"][0]["step"]) == 4 * 2 * 2


@pytest.mark.slow
def test_overlapped_run_reports_an_env_failure_and_resumes(tmp_path):
    trainer = _trainer(total_steps=1200, checkpoint_every=5, overlap=True)
    with pytest.raises(KeyboardInterrupt):  # raised in the prefetch thread, re-raised by the learner
        trainer.train(make_env=functools.partial(_CrashingEnv, crash_at=330), policy_options=TINY, reward=None,
                      output_dir=tmp_path, seed=0)  # fmt: skip
    saved = read_checkpoint(path=latest_checkpoint(output_dir=tmp_path))
    assert saved["update"] == 15 and saved["env_steps"] == 600
    resumed = _trainer(total_steps=1200, checkpoint_every=5, overlap=True)
    path = resumed.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=tmp_path, seed=0)
    assert read_checkpoint(path=path)["update"] == 30
