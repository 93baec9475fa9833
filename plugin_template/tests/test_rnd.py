"""The learned image reward: registered lazily, conforms, and trains with PPO (a few updates)."""

import numpy as np
import pytest
import torch
from explore_plugin_example.rnd import RGBRandomNetworkDistillation

from core.plugins import get_registry
from core.testing import make_batch, parametrize_with_checks


def test_rnd_is_registered_by_this_distribution():
    registry = get_registry(refresh=True)
    assert registry.get("reward", "example-rgb-rnd") is RGBRandomNetworkDistillation
    assert registry.entry("reward", "example-rgb-rnd").distribution == "explore-plugin-example"


@parametrize_with_checks([RGBRandomNetworkDistillation])
def test_conformance(plugin, check):
    check(plugin)


def test_training_lowers_the_error_on_seen_frames():
    reward = RGBRandomNetworkDistillation(lr=3e-3)
    batch = make_batch(steps=4, envs=2, seed=0)
    first = reward.update(batch=batch)["rnd_loss"]
    for _ in range(12):
        last = reward.update(batch=batch)["rnd_loss"]
    assert last < 0.7 * first


def test_a_few_ppo_updates_with_the_rgb_reward(tmp_path):
    from explore_plugins.learning.checkpoint import read_checkpoint
    from explore_plugins.learning.ppo import PPOTrainer
    from explore_plugins.learning.toy_env import ToyExplorationEnv

    reward = RGBRandomNetworkDistillation(lr=1e-3)
    before = {k: v.clone() for k, v in reward.predictor.state_dict().items()}
    trainer = PPOTrainer(total_steps=120, num_envs=2, vectorization="sync", rollout_length=20, ppo_epochs=1,
                         checkpoint_every=1)  # fmt: skip
    tiny = {"feature_dim": 16, "fused_dim": 32, "embed_dim": 8, "hidden_dim": 32, "head_dim": 16}
    path = trainer.train(make_env=ToyExplorationEnv, policy_options=tiny, reward=reward, output_dir=tmp_path, seed=0)
    logs = trainer.last_loop.last_logs
    assert np.isfinite(logs["reward/rnd_loss"]) and logs["rollout/batch_reward"] > 0  # the bonus reached PPO
    after = reward.predictor.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)  # the predictor was trained
    saved = read_checkpoint(path=path)["reward_state"]
    assert set(saved) == {"target", "predictor", "optimizer", "error_stats"}
    fresh = RGBRandomNetworkDistillation()
    fresh.load_state_dict(saved)
    assert all(torch.equal(fresh.predictor.state_dict()[k], after[k]) for k in after)
    with pytest.raises(ValueError, match="lr > 0"):
        RGBRandomNetworkDistillation(lr=0)
