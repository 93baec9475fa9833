"""The PPO update's speed-ups compute what they replace: OpenCV block means == ``avg_pool2d``,
the update's GRU path == the evaluation path, and bfloat16 encoders only where asked."""

import pytest
import torch

from core.errors import ConfigError
from explore_plugins.learning.policy_net import START_ACTION, ExplorationPolicyNet, PolicyNetConfig
from explore_plugins.learning.ppo import PPOTrainer
from explore_plugins.learning.toy_env import ToyExplorationEnv

SMALL = {"hidden_dim": 16, "fused_dim": 16, "feature_dim": 8, "head_dim": 8}


def _obs(batch, px, seed=0, lead=()):
    g = torch.Generator().manual_seed(seed)
    shape = (*lead, batch)
    return {
        "rgb": torch.randint(0, 256, (*shape, px, px, 3), dtype=torch.uint8, generator=g),
        "fine_map": torch.randint(0, 256, (*shape, px, px, 2), dtype=torch.uint8, generator=g),
        "coarse_map": torch.randint(0, 256, (*shape, px, px, 2), dtype=torch.uint8, generator=g),
        "prev_action": torch.randint(0, START_ACTION + 1, shape, generator=g),
        "collision": torch.randint(0, 2, shape, generator=g),
    }


@pytest.mark.parametrize(("px", "downsample"), [(84, 3), (84, 2), (24, 4), (25, 3)])  # 25: not divisible
def test_prepared_images_are_avg_pool2d_of_the_frames(px, downsample):
    net = ExplorationPolicyNet(config=PolicyNetConfig(downsample=downsample, **SMALL))
    obs = _obs(5, px)
    images = net.prepare_images(obs)
    for key, image in images.items():
        expected = torch.nn.functional.avg_pool2d(
            obs[key].permute(0, 3, 1, 2).float() / 255.0, downsample, ceil_mode=True
        )
        assert image.shape == expected.shape
        torch.testing.assert_close(image, expected, rtol=0, atol=1e-6)
        assert image.is_contiguous(memory_format=torch.channels_last)  # the layout the convolutions like


def test_update_path_gru_gives_the_evaluation_path_values():
    torch.manual_seed(0)
    net = ExplorationPolicyNet(config=PolicyNetConfig(downsample=2, **SMALL))
    length, batch = 7, 3
    seq = _obs(batch, 24, lead=(length,))
    masks = torch.ones(length, batch)
    masks[2, 0] = masks[5, 2] = 0.0
    h0 = torch.randn(batch, 16)
    with torch.no_grad():
        expected = net.forward_sequence(seq, h0, masks)  # nn.GRU, segment by segment
    got = net.forward_sequence(seq, h0, masks)  # the hand-written GRU (autograd on)
    assert got[0].requires_grad
    for a, b in zip(got, expected):
        torch.testing.assert_close(a.detach(), b, rtol=1e-5, atol=1e-6)


def test_bfloat16_encoders_run_in_bfloat16_and_keep_float32_weights_and_outputs():
    net = ExplorationPolicyNet(config=PolicyNetConfig(downsample=2, **SMALL))
    seen = []
    hook = net.rgb_encoder.net[0].register_forward_hook(lambda m, i, o: seen.append(o.dtype))
    obs = _obs(4, 24)
    h0 = net.initial_state(batch=4)
    float_logits, _, _ = net(obs, h0, torch.ones(4))
    net.encoder_dtype = torch.bfloat16
    logits, values, _ = net(obs, h0, torch.ones(4))
    hook.remove()
    assert seen == [torch.float32, torch.bfloat16]
    assert logits.dtype == values.dtype == torch.float32
    assert all(p.dtype == torch.float32 for p in net.parameters())
    assert not torch.equal(logits, float_logits)  # it did compute in another precision
    torch.testing.assert_close(logits, float_logits, rtol=0, atol=0.05)


def test_a_bfloat16_ppo_run_trains_and_the_option_is_checked(tmp_path):
    trainer = PPOTrainer(total_steps=80, num_envs=2, vectorization="sync", rollout_length=20, ppo_epochs=2,
                         encoder_precision="bfloat16")  # fmt: skip
    trainer.train(make_env=ToyExplorationEnv, policy_options=SMALL, reward=None, output_dir=tmp_path, seed=0)
    logs = trainer.last_loop.last_logs
    assert trainer.last_loop.net.encoder_dtype == torch.bfloat16
    assert all(torch.isfinite(torch.tensor(v)) for k, v in logs.items() if k.startswith("loss/"))
    assert logs["perf/update_s"] > 0 and logs["perf/rollout_wait_s"] >= 0
    with pytest.raises(ConfigError, match="encoder_precision.*float32.*bfloat16"):
        PPOTrainer(encoder_precision="float16")


def test_whole_sequence_mini_batches_gather_what_indexing_gives():
    from explore_plugins.learning.rollout import RolloutStorage

    steps, envs = 6, 5
    storage = RolloutStorage(steps=steps, num_envs=envs, obs_shapes={k: (4, 4, 3) for k in ("rgb", "fine_map", "coarse_map")},
                             hidden_dim=3)  # fmt: skip
    g = torch.Generator().manual_seed(0)
    for value in (*storage.obs.values(), storage.actions):
        value.copy_(torch.randint(0, 3, value.shape, generator=g))
    storage.advantages = torch.randn(steps, envs, generator=g)
    storage.hidden.copy_(torch.randn(storage.hidden.shape, generator=g))  # tells the envs apart
    storage.put_images(t=0, images={"rgb": torch.rand(envs, 3, 2, 2, generator=g)})
    for t in range(1, steps + 1):
        storage.put_images(t=t, images={"rgb": torch.rand(envs, 3, 2, 2, generator=g)})
    batches = list(
        storage.mini_batches(num_mini_batch=2, chunk_length=steps, generator=torch.Generator().manual_seed(1))
    )
    columns = []
    for batch in batches:
        env_ids = [int(torch.nonzero((storage.hidden[0] == h).all(dim=1))[0]) for h in batch.hidden0]
        columns += env_ids
        index = torch.tensor(env_ids)
        assert torch.equal(batch.images["rgb"], storage.images["rgb"][:steps][:, index])
        # and in the channels-last layout the rollout made them in (the convolutions' fast one)
        assert batch.images["rgb"].flatten(0, 1).is_contiguous(memory_format=torch.channels_last)
        assert torch.equal(batch.actions, storage.actions[:, index])
        assert torch.equal(batch.advantages, storage.advantages[:, index])
        assert torch.equal(batch.obs["collision"], storage.obs["collision"][:steps][:, index])
    assert sorted(columns) == list(range(envs))


def test_rollout_nice_lowers_the_env_workers_priority_only():
    import os

    from explore_plugins.learning.vec_env import make_vector_env

    base = os.getpriority(os.PRIO_PROCESS, 0)
    envs = make_vector_env(make_env=ToyExplorationEnv, num_envs=2, vectorization="batched", seed=0, worker_nice=3)
    try:
        envs.reset(seed=0)  # the workers have built their envs (and set their priority) by now
        assert [os.getpriority(os.PRIO_PROCESS, p.pid) for p in envs._processes] == [min(19, base + 3)] * 2
    finally:
        envs.close()
    sync = make_vector_env(make_env=ToyExplorationEnv, num_envs=1, vectorization="sync", seed=0, worker_nice=3)
    sync.close()
    assert os.getpriority(os.PRIO_PROCESS, 0) == base  # in-process envs leave the learner alone
