"""GAE/returns on a hand-computed case, and the recurrent mini-batch layout."""

import numpy as np
import pytest
import torch

from core.errors import ConfigError
from explore_plugins.learning.rollout import RolloutStorage, compute_gae


def test_gae_matches_hand_computation_with_an_episode_end():
    # One env, three steps; the episode ends after step 1 (dones[1] = 1).
    rewards = torch.tensor([[1.0], [0.0], [2.0]])
    values = torch.tensor([[0.5], [1.0], [0.2]])
    dones = torch.tensor([[0.0], [1.0], [0.0]])
    next_value = torch.tensor([0.4])
    gamma, lam = 0.9, 0.8
    # Backwards by hand:
    d2 = 2.0 + 0.9 * 0.4 - 0.2  # 2.16
    a2 = d2
    d1 = 0.0 + 0.0 - 1.0  # terminal: no bootstrap
    a1 = d1  # and no recursion across the end
    d0 = 1.0 + 0.9 * 1.0 - 0.5  # 1.4
    a0 = d0 + 0.9 * 0.8 * a1  # 1.4 - 0.72 = 0.68
    adv, ret = compute_gae(
        rewards=rewards, values=values, dones=dones, next_value=next_value, gamma=gamma, gae_lambda=lam
    )
    assert adv[:, 0].tolist() == pytest.approx([a0, a1, a2])
    assert ret[:, 0].tolist() == pytest.approx([a0 + 0.5, a1 + 1.0, a2 + 0.2])


def test_gae_with_lambda_one_is_discounted_return_minus_value():
    rewards = torch.tensor([[1.0, 0.0], [1.0, 1.0]])
    values = torch.zeros(2, 2)
    dones = torch.zeros(2, 2)
    adv, ret = compute_gae(
        rewards=rewards, values=values, dones=dones, next_value=torch.tensor([1.0, 0.0]), gamma=0.5, gae_lambda=1.0
    )
    assert ret[:, 0].tolist() == pytest.approx([1 + 0.5 * 1 + 0.25 * 1, 1 + 0.5 * 1])
    assert ret[:, 1].tolist() == pytest.approx([0 + 0.5 * 1, 1.0])


def _filled_storage(steps=4, envs=3):
    storage = RolloutStorage(
        steps=steps,
        num_envs=envs,
        obs_shapes={"rgb": (2, 2, 3), "fine_map": (2, 2, 2), "coarse_map": (2, 2, 2)},
        hidden_dim=5,
    )
    for t in range(steps):
        storage.insert(
            next_obs={"rgb": torch.full((envs, 2, 2, 3), t + 1, dtype=torch.uint8)},
            features=torch.arange(envs).float().unsqueeze(1).repeat(1, 5) + 10 * (t + 1),
            next_masks=torch.ones(envs),
            actions=torch.full((envs,), t),
            log_probs=torch.zeros(envs),
            values=torch.zeros(envs),
            rewards=torch.arange(envs).float() + 100 * t,
            dones=torch.zeros(envs),
        )
    return storage


def test_mini_batches_cover_every_step_once_with_chunk_start_states():
    storage = _filled_storage()
    storage.finish(next_value=torch.zeros(3), gamma=0.99, gae_lambda=0.95)
    seen = []
    batches = list(storage.mini_batches(num_mini_batch=3, chunk_length=2, generator=torch.Generator().manual_seed(0)))
    assert len(batches) == 3
    for batch in batches:
        assert batch.actions.shape[0] == 2
        # actions encode time: a chunk is two consecutive steps.
        assert (batch.actions[1] - batch.actions[0] == 1).all()
        # the start state is the stored state before the chunk's first step: features of step
        # t0-1 were written as env + 10 * t0, and the very first state is zero.
        for b in range(batch.actions.shape[1]):
            t0 = int(batch.actions[0, b])
            state = float(batch.hidden0[b, 0])
            assert (state == 0.0) if t0 == 0 else (int(state) // 10 == t0 and int(state) % 10 < 3)
        seen += [(int(a), float(r)) for a, r in zip(batch.actions.flatten(), batch.advantages.flatten())]
    assert len(seen) == 12 and len(set(seen)) == 12


def test_mini_batches_reject_impossible_splits():
    storage = _filled_storage(steps=4, envs=1)
    with pytest.raises(ConfigError, match="num_mini_batch 3 exceeds the 2 sequences"):
        list(storage.mini_batches(num_mini_batch=3, chunk_length=2, generator=torch.Generator()))
    with pytest.raises(ConfigError, match="multiple of chunk_length 3"):
        list(storage.mini_batches(num_mini_batch=1, chunk_length=3, generator=torch.Generator()))


def test_reward_batch_carries_observations_only_for_rewards_that_declare_them():
    from core.interfaces import Reward
    from explore_plugins.learning.training_loop import reward_batch

    class Plain(Reward):
        id = "plain"

        def reset(self, *, context):
            pass

        def __call__(self, *, transition):
            return 0.0

    class Seeing(Plain):
        id = "seeing"
        needs_observations = True

    storage = RolloutStorage(steps=3, num_envs=2, obs_shapes={"rgb": (4, 4, 3), "fine_map": (4, 4, 2),
                                                              "coarse_map": (4, 4, 2)}, hidden_dim=5)  # fmt: skip
    storage.obs["rgb"][2, 1] = 7
    last = torch.zeros(2, 5)
    plain = reward_batch(reward=Plain(), storage=storage, last_features=last)
    assert set(plain) == {"actions", "valid", "features", "next_features"}
    seeing = reward_batch(reward=Seeing(), storage=storage, last_features=last)
    assert set(seeing) == {"actions", "valid", "observations", "next_observations"}
    assert seeing["observations"]["rgb"].shape == (3, 2, 4, 4, 3)
    assert seeing["next_observations"]["rgb"][1, 1, 0, 0, 0] == 7 == seeing["observations"]["rgb"][2, 1, 0, 0, 0]
    assert np.shares_memory(seeing["observations"]["rgb"], storage.obs["rgb"].numpy())  # a view, not a copy
