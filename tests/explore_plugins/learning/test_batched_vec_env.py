"""BatchedVectorEnv (several envs per worker process, one shared-memory batch): it must step
exactly like gymnasium's SyncVectorEnv under the same seeds, report finished episodes the same
way, surface worker errors, and train PPO deterministically, resumable, at batch num_envs."""

import functools

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from core.errors import ConfigError, TrainingError
from explore_plugins.learning.batched_vec_env import BatchedVectorEnv, merge_infos, split_envs
from explore_plugins.learning.checkpoint import read_checkpoint
from explore_plugins.learning.policy_net import ExplorationPolicyNet, PolicyNetConfig
from explore_plugins.learning.ppo import PPOTrainer
from explore_plugins.learning.toy_env import ToyExplorationEnv
from explore_plugins.learning.vec_env import episode_ends, make_vector_env

TINY = {"feature_dim": 16, "fused_dim": 32, "embed_dim": 8, "hidden_dim": 32, "head_dim": 16}


def test_split_envs_is_contiguous_and_even_and_checks_its_input():
    assert split_envs(num_envs=5, num_workers=2) == [[0, 1, 2], [3, 4]]
    assert split_envs(num_envs=4, num_workers=4) == [[0], [1], [2], [3]]
    with pytest.raises(ConfigError, match="num_workers"):
        split_envs(num_envs=2, num_workers=3)


def test_merge_infos_uses_gymnasium_masks():
    merged = merge_infos([{"a": 1.0}, None, {"a": 3.0, "b": 2}], num_envs=3)
    assert merged["a"].tolist() == [1.0, 0.0, 3.0] and merged["_a"].tolist() == [True, False, True]
    assert merged["b"].tolist() == [0, 0, 2] and merged["_b"].tolist() == [False, False, True]


def test_steps_like_sync_vector_env_under_the_same_seeds():
    make = functools.partial(ToyExplorationEnv, max_steps=7)
    batched = BatchedVectorEnv([make] * 5, num_workers=2)
    sync = SyncVectorEnv([make] * 5, autoreset_mode=AutoresetMode.SAME_STEP)
    try:
        seeds = [4, 8, 15, 16, 23]
        obs_b, _ = batched.reset(seed=seeds)
        obs_s, _ = sync.reset(seed=seeds)
        rng = np.random.default_rng(0)
        ended = 0
        for _ in range(20):  # crosses two episode ends per env (max_steps 7)
            for key in obs_s:
                np.testing.assert_array_equal(obs_b[key], obs_s[key], err_msg=key)
            actions = rng.integers(0, 3, size=5)
            obs_b, rew_b, term_b, trunc_b, info_b = batched.step(actions)
            obs_s, rew_s, term_s, trunc_s, info_s = sync.step(actions)
            np.testing.assert_allclose(rew_b, rew_s)
            assert term_b.tolist() == term_s.tolist() and trunc_b.tolist() == trunc_s.tolist()
            done = term_b | trunc_b
            rows = episode_ends(info=info_b, done=done)
            assert len(rows) == int(done.sum())
            ended += len(rows)
        assert ended == 10
    finally:
        batched.close()
        sync.close()


class _BrokenEnv(ToyExplorationEnv):
    def step(self, action):
        raise RuntimeError("simulator exploded")


def test_a_failing_worker_raises_a_training_error_with_its_traceback():
    envs = BatchedVectorEnv([_BrokenEnv] * 2, num_workers=2)
    envs.reset(seed=[0, 1])
    with pytest.raises(TrainingError, match="simulator exploded"):
        envs.step(np.zeros(2, dtype=np.int64))
    envs.close()


@pytest.mark.slow  # 18 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_ppo_with_batched_workers_is_seeded_and_resumes(tmp_path):
    def train(folder, total_steps):
        trainer = PPOTrainer(
            total_steps=total_steps,
            num_envs=4,
            vectorization="batched",
            num_workers=2,
            rollout_length=10,
            num_mini_batch=2,
            ppo_epochs=1,
            checkpoint_every=2,
        )
        return trainer.train(make_env=ToyExplorationEnv, policy_options=TINY, reward=None, output_dir=folder, seed=1)

    first = read_checkpoint(path=train(tmp_path / "a", 80))
    again = read_checkpoint(path=train(tmp_path / "b", 80))
    assert first["update"] == 2 and first["env_steps"] == 80
    for name, tensor in first["model"].items():
        assert np.array_equal(tensor.numpy(), again["model"][name].numpy()), name
    resumed = read_checkpoint(path=train(tmp_path / "a", 160))  # same folder: continues from update 2
    assert resumed["update"] == 4 and resumed["env_steps"] == 160
    assert resumed["optimizer"]["state"][0]["step"] == 2 * first["optimizer"]["state"][0]["step"]


def test_make_vector_env_names_the_new_mode_in_its_error():
    with pytest.raises(ConfigError, match="'batched', 'async' or 'sync'"):
        make_vector_env(make_env=ToyExplorationEnv, num_envs=2, vectorization="threads", seed=0)


def test_downsample_option_halves_the_encoder_input_and_is_checked():
    net = ExplorationPolicyNet(config=PolicyNetConfig(downsample=2, **TINY))
    frames = np.zeros((3, 16, 16, 3), dtype=np.uint8)
    import torch

    pooled = []
    net.rgb_encoder.register_forward_hook(lambda module, args, out: pooled.append(args[0].shape))
    net.encode(
        {
            "rgb": torch.from_numpy(frames),
            "fine_map": torch.zeros(3, 16, 16, 2, dtype=torch.uint8),
            "coarse_map": torch.zeros(3, 16, 16, 2, dtype=torch.uint8),
            "prev_action": torch.zeros(3, dtype=torch.long),
            "collision": torch.zeros(3, dtype=torch.long),
        }
    )
    assert tuple(pooled[0]) == (3, 3, 8, 8)
    with pytest.raises(ConfigError, match="downsample"):
        PolicyNetConfig.from_options({"downsample": 0})
