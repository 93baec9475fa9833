"""The actor-critic: the paper's layout, sequence unroll == step-by-step, the ResNet-18 option."""

import pytest
import torch

from core.errors import CheckpointError, ConfigError
from explore_plugins.learning.policy_net import (
    START_ACTION,
    ExplorationPolicyNet,
    PolicyNetConfig,
    ResNet18Trunk,
)


def _obs(batch, px=24, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "rgb": torch.randint(0, 256, (batch, px, px, 3), dtype=torch.uint8, generator=g),
        "fine_map": torch.randint(0, 2, (batch, px, px, 2), dtype=torch.uint8, generator=g) * 255,
        "coarse_map": torch.randint(0, 2, (batch, px, px, 2), dtype=torch.uint8, generator=g) * 255,
        "prev_action": torch.randint(0, START_ACTION + 1, (batch,), generator=g),
        "collision": torch.randint(0, 2, (batch,), generator=g),
    }


def test_default_layout_follows_spec():
    net = ExplorationPolicyNet(config=PolicyNetConfig())
    assert net.rgb_encoder(torch.zeros(1, 3, 84, 84)).shape == (1, 128)
    assert net.fuse[0].in_features == 384 and net.fuse[0].out_features == 512
    assert net.action_embedding.embedding_dim == 32 and net.collision_embedding.embedding_dim == 32
    assert net.pre_gru[0].in_features == 512 + 64 and net.gru.hidden_size == 512
    assert [m.out_features for m in net.actor if isinstance(m, torch.nn.Linear)] == [256, 3]
    assert [m.out_features for m in net.critic if isinstance(m, torch.nn.Linear)] == [256, 1]
    logits, values, hidden = net(_obs(2, px=84), net.initial_state(batch=2), torch.zeros(2))
    assert logits.shape == (2, 3) and values.shape == (2,) and hidden.shape == (2, 512)


def test_sequence_unroll_equals_step_by_step_with_episode_reset():
    torch.manual_seed(0)
    net = ExplorationPolicyNet(config=PolicyNetConfig(hidden_dim=16, fused_dim=16, feature_dim=8, head_dim=8))
    length, batch = 5, 2
    steps = [_obs(batch, seed=t) for t in range(length)]
    seq = {k: torch.stack([s[k] for s in steps]) for k in steps[0]}
    masks = torch.ones(length, batch)
    masks[3, 1] = 0.0  # env 1 starts a new episode at t=3
    h0 = torch.randn(batch, 16)
    logits, values, states = net.forward_sequence(seq, h0, masks)
    h = h0
    for t in range(length):
        lt, vt, h = net(steps[t], h, masks[t])
        torch.testing.assert_close(lt, logits[t])
        torch.testing.assert_close(vt, values[t])
    # the reset really cleared the state: env 1 at t=3 does not depend on h0
    _, _, states2 = net.forward_sequence(seq, h0 * 0 + 5.0, masks)
    torch.testing.assert_close(states[3:, 1], states2[3:, 1])
    assert not torch.allclose(states[2, 1], states2[2, 1])


def test_resnet18_trunk_has_resnet18_size_and_loads_a_local_state_dict(tmp_path):
    trunk = ResNet18Trunk(in_channels=3)
    params = sum(p.numel() for p in trunk.parameters())
    assert params == 11_689_512 - 513_000  # torchvision resnet18 minus its 1000-way fc
    state = {k: torch.full_like(v, 0.01) if v.is_floating_point() else v for k, v in trunk.state_dict().items()}
    state["fc.weight"], state["fc.bias"] = torch.zeros(1000, 512), torch.zeros(1000)
    path = tmp_path / "resnet18.pth"
    torch.save(state, path)
    maps = ResNet18Trunk(in_channels=2)
    maps.load_imagenet(path=str(path))  # 3-channel filters averaged onto 2 channels
    assert torch.allclose(maps.conv1.weight, torch.full_like(maps.conv1.weight, 0.01))
    net = ExplorationPolicyNet(
        config=PolicyNetConfig(encoder="resnet18", freeze_encoders=True, pretrained_path=str(path))
    )
    assert not any(p.requires_grad for p in net.rgb_encoder.trunk.parameters())
    net.train()
    assert not net.rgb_encoder.trunk.training  # frozen BatchNorm stays in eval mode
    logits, _, _ = net(_obs(1, px=64), net.initial_state(batch=1), torch.zeros(1))
    assert logits.shape == (1, 3)
    (tmp_path / "bad.pth").write_bytes(b"not a state dict")
    with pytest.raises(CheckpointError, match="bad.pth"):
        ResNet18Trunk(in_channels=3).load_imagenet(path=str(tmp_path / "bad.pth"))


def test_options_are_checked_and_runtime_options_ignored():
    assert PolicyNetConfig.from_options({"checkpoint": "x.pt", "greedy": True, "hidden_dim": 64}).hidden_dim == 64
    with pytest.raises(ConfigError, match="unknown option.*hiden_dim"):
        PolicyNetConfig.from_options({"hiden_dim": 64})
    with pytest.raises(ConfigError, match="encoder: expected one of"):
        PolicyNetConfig.from_options({"encoder": "vgg"})


def test_resnet18_imagenet_weights_reach_every_encoder_and_only_pretrained_trunks_freeze(tmp_path):
    trunk = ResNet18Trunk(in_channels=3)
    state = {k: torch.full_like(v, 0.02) if v.is_floating_point() else v for k, v in trunk.state_dict().items()}
    path = tmp_path / "resnet18.pth"
    torch.save(state, path)
    net = ExplorationPolicyNet(config=PolicyNetConfig(encoder="resnet18", freeze_encoders=True,
                                                      pretrained_path=str(path)))  # fmt: skip
    for encoder in (net.rgb_encoder, net.fine_encoder, net.coarse_encoder):  # the paper: all three
        assert torch.allclose(encoder.trunk.layer3[0].conv1.weight, torch.tensor(0.02))
        assert torch.allclose(encoder.trunk.conv1.weight, torch.tensor(0.02))  # 2-channel: averaged filters
        assert not any(p.requires_grad for p in encoder.trunk.parameters())
        assert all(p.requires_grad for p in encoder.proj.parameters())
    scratch = ExplorationPolicyNet(config=PolicyNetConfig(encoder="resnet18"))
    assert all(p.requires_grad for p in scratch.rgb_encoder.trunk.parameters())  # random trunks train
    with pytest.raises(ConfigError, match="freeze_encoders: only pretrained trunks"):
        PolicyNetConfig.from_options({"encoder": "resnet18", "freeze_encoders": True})


def test_resnet18_inputs_get_imagenet_normalisation():
    from explore_plugins.learning.policy_net import ResNetEncoder

    encoder = ResNetEncoder(in_channels=3, out_dim=8, frozen=False, pretrained_path=None).eval()
    seen = []
    encoder.trunk.conv1.register_forward_hook(lambda module, inputs, output: seen.append(inputs[0]))
    x = torch.rand(2, 3, 32, 32)
    encoder(x)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    torch.testing.assert_close(seen[0], (x - mean) / std)
    # Not part of the state dict: checkpoints keep their shapes and load as before.
    assert not any("input_mean" in k for k in encoder.state_dict())


@pytest.mark.parametrize("downsample", [1, 3])
def test_prepared_images_give_the_same_outputs_and_gradients_as_raw_observations(downsample):
    # The rollout keeps prepare_images() of each frame and the update reuses them: bit-identical.
    torch.manual_seed(0)
    config = PolicyNetConfig(hidden_dim=16, fused_dim=16, feature_dim=8, head_dim=8, downsample=downsample)
    net = ExplorationPolicyNet(config=config)
    length, batch = 4, 3
    steps = [_obs(batch, px=28, seed=t) for t in range(length)]
    seq = {k: torch.stack([s[k] for s in steps]) for k in steps[0]}
    images = {k: torch.stack([net.prepare_images(s)[k] for s in steps]) for k in ("rgb", "fine_map", "coarse_map")}
    assert images["rgb"].shape == (length, batch, 3, -(-28 // downsample), -(-28 // downsample))
    masks, h0 = torch.ones(length, batch), torch.randn(batch, 16)
    grads = []
    for kwargs in ({}, {"images": images}):
        net.zero_grad()
        logits, values, states = net.forward_sequence(seq, h0, masks, **kwargs)
        (logits.square().sum() + values.sum()).backward()
        grads.append((logits.detach(), values.detach(), [p.grad.clone() for p in net.parameters()]))
    (la, va, ga), (lb, vb, gb) = grads
    assert torch.equal(la, lb) and torch.equal(va, vb)
    assert all(torch.equal(a, b) for a, b in zip(ga, gb))
    only_other_keys = {k: v for k, v in seq.items() if k in ("prev_action", "collision")}
    assert torch.equal(net.forward_sequence(only_other_keys, h0, masks, images=images)[0], la)


def test_adaptive_pool_passes_an_input_of_its_output_size_through_and_pools_others():
    net = ExplorationPolicyNet(config=PolicyNetConfig(feature_dim=8))
    pool = net.rgb_encoder.net[6]
    x = torch.randn(2, 32, 4, 4)
    assert pool(x) is x
    y = torch.randn(2, 32, 11, 11)
    torch.testing.assert_close(pool(y), torch.nn.functional.adaptive_avg_pool2d(y, 4), rtol=0, atol=0)
