"""The view-localization networks: retrieval network R and pairwise pose predictor P (torch).

Both follow the paper's appendix ("View localization architecture") with a small CNN in place of
the ImageNet ResNet-18 (nothing is downloaded; docs/method.md): a siamese image encoder, then

* R: a 2-layer MLP on the symmetric pair code ``[|a - b|, a * b]`` giving one similarity logit
  (trained with binary cross-entropy; positives are pose-pair samples, negatives far views);
* P: a shared distance MLP applied to ``[f_i, f_j]`` and ``[f_j, f_i]`` (so d_i and d_j share
  parameters, as in the paper's figure), a baseline-magnitude head (regression in radians for
  avd-like, ``magnitude_bins`` classes over [0, 90] deg for mp3d-like) and a sign head (binary).
  With ``pose_fusion: early`` (docs/method.md) P's encoder instead sees the two views stacked
  (6 channels), ``f_ij = enc([x_i, x_j])`` and ``f_ji = enc([x_j, x_i])``, and the same heads read
  ``f_ij`` (d_i, |beta|, sign) and ``f_ji`` (d_j).

With ``pose_depth`` (docs/method.md) P's views carry a fourth channel, the view's depth (metres /
``DEPTH_SCALE_M``, clipped at ``MAX_DEPTH_M``); R always sees RGB.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

MAX_BASELINE = math.pi / 2  # |beta| <= 90 deg by the pair sampling
POSE_FUSIONS = ("siamese", "early")
BETA_DECODINGS = ("sign", "expected")
DEPTH_SCALE_M = 5.0  # the depth channel is depth / 5 m, so typical indoor depths land in [0, 2]
MAX_DEPTH_M = 10.0


@dataclass(frozen=True)
class ViewLocalizationConfig:
    """Architecture of R and P (stored in the checkpoint, so evaluation rebuilds the same nets)."""

    image_px: int = 48  # views are resized to this square size before the encoder
    feature_dim: int = 128  # the encoder's output size
    hidden_dim: int = 128  # the MLP heads' hidden size
    magnitude_bins: int = 0  # 0: regress |beta| (avd-like); > 0: that many classes (mp3d-like: 15)
    pose_fusion: str = "siamese"  # P's encoder: "siamese" (the paper's) or "early" (views stacked)
    pose_depth: bool = False  # P's views carry a depth channel (not the paper's: docs/method.md)

    def to_dict(self) -> dict:
        return asdict(self)


class ImageEncoder(nn.Module):
    """A small CNN: (B, 3, S, S) float images in [0, 1] -> (B, feature_dim)."""

    def __init__(self, *, image_px: int, feature_dim: int, channels: int = 3) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(channels, 16, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),
        )  # fmt: skip
        side = math.ceil(image_px / 16)
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(64 * side * side, feature_dim), nn.ReLU())

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.fc(self.conv(images))


def images_to_tensor(rgb: np.ndarray, *, image_px: int) -> torch.Tensor:
    """(N, H, W, 3) uint8 views -> (N, 3, image_px, image_px) float in [0, 1] (area resize)."""
    x = torch.from_numpy(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).float().div_(255.0)
    if x.shape[-1] != image_px or x.shape[-2] != image_px:
        x = F.interpolate(x, size=(image_px, image_px), mode="area")
    return x


def views_to_tensor(rgb: np.ndarray, depth: np.ndarray | None, *, image_px: int) -> torch.Tensor:
    """(N, H, W, 3) uint8 views and their (N, H, W) depth in metres (or None) -> (N, 3 or 4,
    image_px, image_px): :func:`images_to_tensor` plus the depth channel (area resize)."""
    x = images_to_tensor(rgb, image_px=image_px)
    if depth is None:
        return x
    d = torch.from_numpy(np.ascontiguousarray(depth, np.float32))[:, None].clamp_(0.0, MAX_DEPTH_M) / DEPTH_SCALE_M
    if d.shape[-1] != image_px or d.shape[-2] != image_px:
        d = F.interpolate(d, size=(image_px, image_px), mode="area")
    return torch.cat([x, d], dim=1)


class RetrievalNet(nn.Module):
    """R: similarity logit of two views (siamese encoder + 2-layer MLP on a symmetric code)."""

    def __init__(self, config: ViewLocalizationConfig) -> None:
        super().__init__()
        self.encoder = ImageEncoder(image_px=config.image_px, feature_dim=config.feature_dim)
        self.head = nn.Sequential(
            nn.Linear(2 * config.feature_dim, config.hidden_dim), nn.ReLU(), nn.Linear(config.hidden_dim, 1)
        )

    def pair_logits(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Logits (B,) of encoded pairs ``a``, ``b`` (B, F)."""
        return self.head(torch.cat([(a - b).abs(), a * b], dim=-1)).squeeze(-1)

    def forward(self, x_i: torch.Tensor, x_j: torch.Tensor) -> torch.Tensor:
        return self.pair_logits(self.encoder(x_i), self.encoder(x_j))


class PosePredictor(nn.Module):
    """P: (d_i, d_j, |beta|, sign(beta)) of a view pair; see the module docstring."""

    def __init__(self, config: ViewLocalizationConfig) -> None:
        super().__init__()
        if config.pose_fusion not in POSE_FUSIONS:
            raise ValueError(f"pose_fusion: expected one of {POSE_FUSIONS}, got {config.pose_fusion!r}")
        self.config = config
        self.early = config.pose_fusion == "early"
        f, h = config.feature_dim, config.hidden_dim
        channels = (4 if config.pose_depth else 3) * (2 if self.early else 1)
        self.encoder = ImageEncoder(image_px=config.image_px, feature_dim=f, channels=channels)
        code = f if self.early else 2 * f
        self.distance = nn.Sequential(nn.Linear(code, h), nn.ReLU(), nn.Linear(h, 1))
        out = config.magnitude_bins if config.magnitude_bins > 0 else 1
        self.magnitude = nn.Sequential(nn.Linear(code, h), nn.ReLU(), nn.Linear(h, out))
        self.sign = nn.Sequential(nn.Linear(code, h), nn.ReLU(), nn.Linear(h, 1))

    def heads(self, a: torch.Tensor, b: torch.Tensor) -> dict[str, torch.Tensor]:
        """The heads on the siamese codes ``a``, ``b`` (B, F) of the two views."""
        return self._heads(torch.cat([a, b], dim=-1), torch.cat([b, a], dim=-1))

    def _heads(self, ab: torch.Tensor, ba: torch.Tensor) -> dict[str, torch.Tensor]:
        return {
            "d_i": self.distance(ab).squeeze(-1),
            "d_j": self.distance(ba).squeeze(-1),
            "magnitude": self.magnitude(ab).squeeze(-1),  # (B,) radians, or (B, bins) logits
            "sign": self.sign(ab).squeeze(-1),  # logit of beta > 0
        }

    def forward(self, x_i: torch.Tensor, x_j: torch.Tensor) -> dict[str, torch.Tensor]:
        """The heads' outputs for view pairs ``x_i``, ``x_j`` (B, C, S, S): j relative to i."""
        if self.early:
            return self._heads(self.encoder(torch.cat([x_i, x_j], dim=1)), self.encoder(torch.cat([x_j, x_i], dim=1)))
        return self.heads(self.encoder(x_i), self.encoder(x_j))

    def bin_centres(self) -> torch.Tensor:
        n = self.config.magnitude_bins
        return (torch.arange(n, dtype=torch.float32) + 0.5) * (MAX_BASELINE / n)

    def decode(self, out: dict[str, torch.Tensor], *, beta_decoding: str = "sign") -> torch.Tensor:
        """(B, 3) predicted ``(d_i, d_j, beta)`` from the heads' outputs.

        ``beta_decoding``: ``"sign"`` (the paper's) gives beta the sign the sign head prefers;
        ``"expected"`` gives beta its expected value under the sign head's probability p,
        ``(2p - 1) |beta|``, so an unsure P (p near 1/2) does not swing the candidate sideways
        (docs/method.md)."""
        if beta_decoding not in BETA_DECODINGS:
            raise ValueError(f"beta_decoding: expected one of {BETA_DECODINGS}, got {beta_decoding!r}")
        if self.config.magnitude_bins > 0:
            magnitude = self.bin_centres()[out["magnitude"].argmax(dim=-1)]
        else:
            magnitude = out["magnitude"].clamp(0.0, MAX_BASELINE)
        if beta_decoding == "expected":
            beta = (2.0 * torch.sigmoid(out["sign"]) - 1.0) * magnitude
        else:
            beta = torch.where(out["sign"] > 0, magnitude, -magnitude)
        return torch.stack([out["d_i"], out["d_j"], beta], dim=-1)

    def loss(self, out: dict[str, torch.Tensor], labels: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        """``L = L_d + L_mag + L_sign`` (MSE on distances; MSE or CE on |beta|; BCE on the sign)."""
        d_loss = F.mse_loss(out["d_i"], labels[:, 0]) + F.mse_loss(out["d_j"], labels[:, 1])
        magnitude = labels[:, 2].abs()
        if self.config.magnitude_bins > 0:
            n = self.config.magnitude_bins
            target = (magnitude / MAX_BASELINE * n).long().clamp(0, n - 1)
            mag_loss = F.cross_entropy(out["magnitude"], target)
        else:
            mag_loss = F.mse_loss(out["magnitude"], magnitude)
        sign_loss = F.binary_cross_entropy_with_logits(out["sign"], (labels[:, 2] > 0).float())
        total = d_loss + mag_loss + sign_loss
        return total, {"loss_distance": d_loss.item(), "loss_magnitude": mag_loss.item(), "loss_sign": sign_loss.item()}
