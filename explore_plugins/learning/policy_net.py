"""The recurrent actor-critic network shared by PPO, imitation and the ``learned`` policy.

paper Sections 2.3-2.4: RGB, fine-map and coarse-map encoders each give 128-D, concatenated and mapped
by an FC layer to 512-D; the previous action and the collision bit get 32-D learned embeddings;
all is concatenated, mapped by FC to 512, fed to a 512-unit GRU, and read by an actor and a critic
head of two FC layers each. The default image encoder is a small CNN that runs on a CPU; the
paper's ResNet-18 (written here with torch only, since torchvision does not install beside this
torch) is an option. As in the paper (Sec. 2.3: "independent pre-trained ResNet-18 models"), a
*local* ImageNet state-dict file initialises all three trunks (the maps' 2-channel ``conv1`` gets
the averaged RGB filters); ``freeze_encoders`` freezes exactly those pretrained trunks; every
ResNet input is normalised with the ImageNet statistics the weights were trained with.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from core.errors import CheckpointError, ConfigError
from core.types import NUM_ACTIONS
from explore_plugins.learning.gru_sequence import gru_sequence

ENCODERS = ("small-cnn", "resnet18")
# The previous-action embedding has one extra row: "no action yet" at the start of an episode.
START_ACTION = NUM_ACTIONS
RUNTIME_OPTIONS = ("checkpoint", "greedy", "device")
IMAGE_KEYS = ("rgb", "fine_map", "coarse_map")


@dataclass(frozen=True)
class PolicyNetConfig:
    """Architecture of the actor-critic; it is the ``policy_options`` of a learning method."""

    encoder: str = "small-cnn"
    """Image encoder: ``small-cnn`` (CPU default) or ``resnet18`` (the paper's)."""
    feature_dim: int = 128
    """Output size of each of the three image encoders."""
    fused_dim: int = 512
    """Size of the FC layer over the concatenated image features."""
    embed_dim: int = 32
    """Size of the previous-action and collision embeddings."""
    hidden_dim: int = 512
    """GRU state size."""
    head_dim: int = 256
    """Hidden width of the actor and critic heads (two FC layers each)."""
    num_actions: int = NUM_ACTIONS
    """Size of the discrete action space."""
    freeze_encoders: bool = False
    """Freeze the pretrained ResNet-18 trunks (the paper froze its ImageNet encoders); needs
    ``pretrained_path`` (freezing random weights would train only the projections)."""
    pretrained_path: str | None = None
    """A local torchvision-format ResNet-18 state dict (``.pth``); nothing is ever downloaded."""
    downsample: int = 1
    """Average-pool factor applied to every image inside the network, before its encoder
    (1 = none, the default; 2 turns 84x84 into 42x42 and makes the CNNs ~3-4x cheaper on a CPU)."""

    @classmethod
    def from_options(cls, options: dict[str, Any] | None, *, where: str = "policy_options") -> PolicyNetConfig:
        """Build from a YAML options dict; unknown keys and bad values are ConfigErrors."""
        # The ``learned`` policy's own runtime options share the YAML block; they are not architecture.
        options = {k: v for k, v in (options or {}).items() if k not in RUNTIME_OPTIONS}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ConfigError(f"{where}: unknown option(s) {unknown}; expected some of {sorted(known)}")
        config = cls(**options)
        if config.encoder not in ENCODERS:
            raise ConfigError(f"{where}.encoder: expected one of {list(ENCODERS)}, got {config.encoder!r}")
        if not (isinstance(config.downsample, int) and config.downsample >= 1):
            raise ConfigError(f"{where}.downsample: expected an integer >= 1, got {config.downsample!r}")
        if config.pretrained_path is not None and config.encoder != "resnet18":
            raise ConfigError(f"{where}.pretrained_path: only the resnet18 encoder takes ImageNet weights")
        if config.freeze_encoders and config.pretrained_path is None:
            raise ConfigError(
                f"{where}.freeze_encoders: only pretrained trunks are frozen; give encoder 'resnet18' and "
                "pretrained_path (a local ImageNet ResNet-18 state dict), or drop freeze_encoders"
            )
        return config


# --------------------------------------------------------------------------- encoders


class _AdaptiveAvgPool2d(nn.AdaptiveAvgPool2d):
    """``nn.AdaptiveAvgPool2d`` that passes an input already of the output size through: the
    pool is then the identity (each output cell averages exactly one input cell), and skipping it
    saved ~8 % of a PPO update's CPU time with 28x28 inputs (whose third conv gives 4x4 already)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = self.output_size
        if x.shape[-2:] == ((size, size) if isinstance(size, int) else tuple(size)):
            return x
        return super().forward(x)


class SmallCNN(nn.Module):
    """Three strided convolutions and an adaptive pool: size-agnostic and cheap on a CPU."""

    def __init__(self, *, in_channels: int, out_dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(in_channels, 16, 5, stride=2, padding=2),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 32, 3, stride=2, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 3, stride=2, padding=1),
            nn.ReLU(inplace=True),
            _AdaptiveAvgPool2d(4),
            nn.Flatten(),
            nn.Linear(32 * 16, out_dim),
            nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class _BasicBlock(nn.Module):
    def __init__(self, inplanes: int, planes: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride=1, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = None
        if stride != 1 or inplanes != planes:
            self.downsample = nn.Sequential(
                nn.Conv2d(inplanes, planes, 1, stride=stride, bias=False), nn.BatchNorm2d(planes)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18Trunk(nn.Module):
    """ResNet-18 up to global pooling, with torchvision's parameter names so its weights load."""

    def __init__(self, *, in_channels: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        widths = (64, 128, 256, 512)
        inplanes = 64
        for index, planes in enumerate(widths, start=1):
            stride = 1 if index == 1 else 2
            layer = nn.Sequential(_BasicBlock(inplanes, planes, stride), _BasicBlock(planes, planes, 1))
            setattr(self, f"layer{index}", layer)
            inplanes = planes
        self.avgpool = nn.AdaptiveAvgPool2d(1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return torch.flatten(self.avgpool(x), 1)

    def load_imagenet(self, *, path: str) -> None:
        """Load a torchvision ResNet-18 state dict from a local file (the ``fc`` head is dropped).

        For inputs with other than 3 channels (the maps), the RGB filters of ``conv1`` are averaged
        and repeated, the usual way of reusing ImageNet filters on other modalities.
        """
        file = Path(path)
        if not file.is_file():
            raise ConfigError(f"policy_options.pretrained_path: no file at {file}")
        try:
            state = torch.load(file, map_location="cpu", weights_only=True)
        except Exception as error:  # torch raises many types for a bad file
            raise CheckpointError(f"{file}: not a readable ResNet-18 state dict ({error})") from error
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        conv1 = state.get("conv1.weight")
        in_channels = self.conv1.weight.shape[1]
        if conv1 is not None and conv1.shape[1] != in_channels:
            state["conv1.weight"] = conv1.mean(dim=1, keepdim=True).repeat(1, in_channels, 1, 1)
        missing, unexpected = self.load_state_dict(state, strict=False)
        if missing or unexpected:
            raise CheckpointError(
                f"{file}: not a ResNet-18 state dict (missing {missing[:5]}, unexpected {unexpected[:5]})"
            )


IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def imagenet_statistics(in_channels: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(mean, std) of shape (1, C, 1, 1): ImageNet's per channel for RGB; for other inputs
    (the 2-channel maps, whose ``conv1`` averages the RGB filters) the channel-averaged values."""
    mean, std = torch.tensor(IMAGENET_MEAN), torch.tensor(IMAGENET_STD)
    if in_channels != 3:
        mean, std = mean.mean().repeat(in_channels), std.mean().repeat(in_channels)
    return mean.view(1, -1, 1, 1), std.view(1, -1, 1, 1)


class ResNetEncoder(nn.Module):
    """ImageNet-normalised ResNet-18 trunk (frozen only when pretrained and asked; a frozen
    trunk stays in eval mode) and a trainable projection."""

    def __init__(self, *, in_channels: int, out_dim: int, frozen: bool, pretrained_path: str | None) -> None:
        super().__init__()
        self.trunk = ResNet18Trunk(in_channels=in_channels)
        if pretrained_path is not None:
            self.trunk.load_imagenet(path=pretrained_path)
        # Normalised whether or not weights are loaded here: an evaluation rebuilds the net from
        # its checkpoint without the ImageNet file and must see the inputs training saw.
        mean, std = imagenet_statistics(in_channels)
        self.register_buffer("input_mean", mean, persistent=False)
        self.register_buffer("input_std", std, persistent=False)
        self.frozen = bool(frozen and pretrained_path is not None)
        if self.frozen:
            self.trunk.requires_grad_(False)
        self.proj = nn.Sequential(nn.Linear(512, out_dim), nn.ReLU(inplace=True))

    def train(self, mode: bool = True) -> ResNetEncoder:
        super().train(mode)
        if self.frozen:  # frozen BatchNorm statistics must not drift with the agent's data
            self.trunk.eval()
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x - self.input_mean) / self.input_std
        if self.frozen:
            with torch.no_grad():
                feats = self.trunk(x)
        else:
            feats = self.trunk(x)
        return self.proj(feats)


def _make_encoder(config: PolicyNetConfig, *, in_channels: int) -> nn.Module:
    if config.encoder == "resnet18":
        return ResNetEncoder(
            in_channels=in_channels,
            out_dim=config.feature_dim,
            frozen=config.freeze_encoders,
            pretrained_path=config.pretrained_path,
        )
    return SmallCNN(in_channels=in_channels, out_dim=config.feature_dim)


# --------------------------------------------------------------------------- actor-critic


def _mlp_head(in_dim: int, hidden: int, out_dim: int, *, gain: float) -> nn.Sequential:
    head = nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out_dim))
    nn.init.orthogonal_(head[2].weight, gain=gain)
    nn.init.zeros_(head[2].bias)
    return head


class ExplorationPolicyNet(nn.Module):
    """Actor-critic over the env's observation dict; see the module docstring for the layout.

    Observations are tensors: ``rgb`` (B,H,W,3) uint8, ``fine_map``/``coarse_map`` (B,P,P,2)
    uint8, ``prev_action`` (B,) long (``START_ACTION`` at an episode start), ``collision`` (B,) long.
    """

    def __init__(self, *, config: PolicyNetConfig) -> None:
        super().__init__()
        self.config = config
        self.rgb_encoder = _make_encoder(config, in_channels=3)
        self.fine_encoder = _make_encoder(config, in_channels=2)
        self.coarse_encoder = _make_encoder(config, in_channels=2)
        self.fuse = nn.Sequential(nn.Linear(3 * config.feature_dim, config.fused_dim), nn.ReLU(inplace=True))
        self.action_embedding = nn.Embedding(config.num_actions + 1, config.embed_dim)
        self.collision_embedding = nn.Embedding(2, config.embed_dim)
        self.pre_gru = nn.Sequential(
            nn.Linear(config.fused_dim + 2 * config.embed_dim, config.hidden_dim), nn.ReLU(inplace=True)
        )
        self.gru = nn.GRU(config.hidden_dim, config.hidden_dim)
        self._init_weights()
        self.actor = _mlp_head(config.hidden_dim, config.head_dim, config.num_actions, gain=0.01)
        self.critic = _mlp_head(config.hidden_dim, config.head_dim, 1, gain=1.0)
        self.encoder_dtype: torch.dtype = torch.float32
        """Precision the three image encoders compute in: ``torch.bfloat16`` runs them under CPU
        autocast (set by a trainer's ``encoder_precision``; the weights stay float32)."""

    def _init_weights(self) -> None:
        # Orthogonal sqrt(2) init (CleanRL's) keeps activations from shrinking through the ReLU
        # stack; with PyTorch's default init, the 0.01-gain actor starves the encoders of gradient
        # and cloning a cue as plain as the collision bit stalls for hundreds of updates.
        for name, module in self.named_modules():
            if "trunk" in name.split("."):
                continue  # the ResNet keeps its own (or ImageNet) initialisation
            if isinstance(module, (nn.Linear, nn.Conv2d)):
                nn.init.orthogonal_(module.weight, gain=math.sqrt(2))
                nn.init.zeros_(module.bias)

    @property
    def hidden_dim(self) -> int:
        return self.config.hidden_dim

    def initial_state(self, *, batch: int) -> torch.Tensor:
        return torch.zeros(batch, self.config.hidden_dim)

    def prepare_images(self, obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The encoders' inputs for a flat batch (B, ...): each image (B,H,W,C) uint8 becomes
        (B,C,H',W') float in [0,1], average-pooled by ``downsample``. A rollout computes them once
        per frame and keeps them, so the update's epochs do not redo it (see :meth:`encode`)."""

        factor = self.config.downsample

        def image(x: torch.Tensor) -> torch.Tensor:
            # The result is a permuted view with channels-last strides, the layout oneDNN's
            # convolutions run fastest on here (torch 2.13 CPU).
            batch, height, width, channels = x.shape
            if factor > 1 and height % factor == 0 and width % factor == 0 and x.device.type == "cpu":
                # OpenCV's area resize by an integer factor is the block mean: per image on the
                # (H, W, C) float layout it took a quarter of the float-convert-and-pool below.
                frames = x.numpy().astype(np.float32)
                size = (width // factor, height // factor)
                pooled = torch.from_numpy(
                    np.stack([cv2.resize(f, size, interpolation=cv2.INTER_AREA) for f in frames]).reshape(
                        batch, size[1], size[0], channels
                    )
                )
                return pooled.div_(255.0).permute(0, 3, 1, 2)
            x = x.permute(0, 3, 1, 2).float().div_(255.0)
            if factor > 1:
                x = nn.functional.avg_pool2d(x, factor, ceil_mode=True)
            return x

        return {key: image(obs[key]) for key in IMAGE_KEYS}

    def encode(self, obs: dict[str, torch.Tensor], images: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """Everything before the GRU, for a flat batch (B, ...) of observations; ``images``, if
        given, are :meth:`prepare_images` of ``obs`` (whose own image keys are then not read)."""
        if images is None:
            images = self.prepare_images(obs)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.encoder_dtype == torch.bfloat16):
            visual = torch.cat(
                [
                    self.rgb_encoder(images["rgb"]),
                    self.fine_encoder(images["fine_map"]),
                    self.coarse_encoder(images["coarse_map"]),
                ],
                dim=1,
            )
        visual = visual.float()
        embedded = torch.cat(
            [
                self.fuse(visual),
                self.action_embedding(obs["prev_action"].long()),
                self.collision_embedding(obs["collision"].long().clamp(0, 1)),
            ],
            dim=1,
        )
        return self.pre_gru(embedded)

    def forward(
        self,
        obs: dict[str, torch.Tensor],
        hidden: torch.Tensor,
        masks: torch.Tensor,
        images: dict[str, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One step for a batch: ``masks`` (B,) is 0 where an episode starts (state is cleared);
        ``images`` optionally the batch's :meth:`prepare_images`.

        Returns (action logits (B,A), values (B,), new hidden (B,H)).
        """
        _, hidden = self.gru(self.encode(obs, images).unsqueeze(0), (hidden * masks.unsqueeze(1)).unsqueeze(0))
        hidden = hidden.squeeze(0)
        return self.actor(hidden), self.critic(hidden).squeeze(1), hidden

    def forward_sequence(
        self,
        obs: dict[str, torch.Tensor],
        hidden0: torch.Tensor,
        masks: torch.Tensor,
        images: dict[str, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Unroll over (L, B, ...) observations from ``hidden0`` (B,H), masks (L,B); ``images``
        optionally (L, B, C, H', W') prepared images (:meth:`prepare_images`) of the same frames.

        The encoders run once over all L*B frames. With autograd on (an update), the GRU runs as
        :func:`~explore_plugins.learning.gru_sequence.gru_sequence`, whose hand-written backward
        costs about half of ``nn.GRU``'s on these short sequences; without (evaluation), ``nn.GRU``
        runs fused over each stretch of time in which no env starts an episode, clearing states
        only at those starts (habitat-lab's trick). Both compute the same equations.
        Returns logits (L,B,A), values (L,B), hidden states (L,B,H) after each step.
        """
        length, batch = masks.shape
        flat = {k: v.reshape(length * batch, *v.shape[2:]) for k, v in obs.items()}
        flat_images = None if images is None else {k: v.flatten(0, 1) for k, v in images.items()}
        inputs = self.encode(flat, flat_images).reshape(length, batch, -1)
        if torch.is_grad_enabled():
            states = gru_sequence(self.gru, inputs, hidden0, masks)
            return self.actor(states), self.critic(states).squeeze(-1), states
        resets = (torch.nonzero((masks[1:] == 0).any(dim=1)).flatten() + 1).tolist()
        starts = [0, *resets, length]
        hidden = hidden0.unsqueeze(0)
        outputs = []
        for begin, end in zip(starts[:-1], starts[1:]):
            out, hidden = self.gru(inputs[begin:end], hidden * masks[begin].view(1, -1, 1))
            outputs.append(out)
        states = torch.cat(outputs)
        return self.actor(states), self.critic(states).squeeze(-1), states


def architecture_signature(model: ExplorationPolicyNet) -> dict[str, Any]:
    """What a checkpoint must match to be loaded into ``model``: the config and the shapes."""
    shapes = {name: list(t.shape) for name, t in model.state_dict().items()}
    digest = hashlib.sha256(json.dumps(shapes, sort_keys=True).encode()).hexdigest()[:16]
    config = asdict(model.config)
    config.pop("pretrained_path")  # where the initial weights came from is not architecture
    return {"config": config, "shapes_sha": digest}


def signature_mismatch(*, expected: dict[str, Any], found: dict[str, Any]) -> list[str]:
    """Human-readable differences between two architecture signatures (empty when equal)."""
    problems = []
    exp_cfg, found_cfg = expected.get("config", {}), found.get("config", {})
    # Options added later are absent from older checkpoints; those were built with the default.
    defaults = asdict(PolicyNetConfig())
    for key in sorted(set(exp_cfg) | set(found_cfg)):
        if exp_cfg.get(key, defaults.get(key)) != found_cfg.get(key, defaults.get(key)):
            problems.append(f"{key}: checkpoint has {found_cfg.get(key)!r}, expected {exp_cfg.get(key)!r}")
    if not problems and expected.get("shapes_sha") != found.get("shapes_sha"):
        problems.append("parameter shapes differ (same config, other code version)")
    return problems
