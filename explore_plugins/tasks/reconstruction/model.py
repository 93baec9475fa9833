"""The reconstruction transformer (paper appendix, "Reconstruction architecture"), and the ONE
function that puts poses into the model's frame.

Observation encoder: the image as its similarity to the K concept centroids (a linear map to the
model width) plus the pose through a 2-layer MLP. A transformer encoder (2 layers, 2 heads)
refines the memory; a transformer decoder (2 layers, 2 heads) is queried by the pose encoding
(the same MLP) of each query pose and predicts a distribution over the K concepts. Loss:
KL(C || C_hat) against the uniform distribution over the J nearest concepts.

Frames: the published code built the poses of training and evaluation in opposite relative
frames. Here :func:`model_inputs` alone turns poses into model inputs, for the trainer, the task
and the reward alike: memory poses relative to the agent's *estimate* of its start pose, query
poses relative to the *true* start pose (which is where the agent's estimated frame begins).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from explore_plugins.tasks.view_localization.geometry import relative_pose

POSE_DIM = 4  # x, y, cos(heading), sin(heading) relative to the start


def pose_encoding(origin: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(N, 4) float32 ``(x, y, cos h, sin h)`` of world ``poses`` (N, 3) in the frame of ``origin`` (3,)."""
    rel = relative_pose(np.asarray(origin, float)[None, :], np.asarray(poses, float).reshape(-1, 3))
    return np.column_stack([rel[:, 0], rel[:, 1], np.cos(rel[:, 2]), np.sin(rel[:, 2])]).astype(np.float32)


def model_inputs(
    *, estimated_poses: np.ndarray, query_poses: np.ndarray, true_start: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(memory pose codes (T, 4), query pose codes (Q, 4)).

    ``estimated_poses`` (T, 3) are the agent's estimates, the first being its start; queries
    (Q, 3) are true world poses, expressed relative to the true start ``true_start`` (3,).
    """
    estimated_poses = np.asarray(estimated_poses, float).reshape(-1, 3)
    return pose_encoding(estimated_poses[0], estimated_poses), pose_encoding(true_start, query_poses)


@dataclass(frozen=True)
class ReconstructionConfig:
    """Model sizes (stored in the checkpoint)."""

    concepts: int = 30
    width: int = 64
    layers: int = 2
    heads: int = 2
    feedforward: int = 128

    def to_dict(self) -> dict:
        return asdict(self)


class ReconstructionModel(nn.Module):
    """Memory of (concept similarities, pose codes) + query pose codes -> concept log-probs."""

    def __init__(self, config: ReconstructionConfig) -> None:
        super().__init__()
        w = config.width
        self.image = nn.Linear(config.concepts, w)
        self.pose = nn.Sequential(nn.Linear(POSE_DIM, w), nn.ReLU(), nn.Linear(w, w))
        enc = nn.TransformerEncoderLayer(w, config.heads, config.feedforward, dropout=0.0, batch_first=True)
        dec = nn.TransformerDecoderLayer(w, config.heads, config.feedforward, dropout=0.0, batch_first=True)
        self.encoder = nn.TransformerEncoder(enc, config.layers, enable_nested_tensor=False)
        self.decoder = nn.TransformerDecoder(dec, config.layers)
        self.out = nn.Linear(w, config.concepts)

    def forward(
        self, similarities: torch.Tensor, memory_poses: torch.Tensor, query_poses: torch.Tensor,
        padding: torch.Tensor | None = None,
    ) -> torch.Tensor:  # fmt: skip
        """(B, Q, K) log-probabilities; inputs (B, T, K), (B, T, 4), (B, Q, 4); ``padding``
        (B, T) True where a memory slot is empty."""
        tokens = self.image(similarities) + self.pose(memory_poses)
        memory = self.encoder(tokens, src_key_padding_mask=padding)
        # Each query is decoded on its own (a one-token target): it attends to itself and the
        # memory only, so its prediction never depends on which other queries are asked.
        q = query_poses.shape[1]
        alone = torch.full((q, q), float("-inf"), device=query_poses.device).fill_diagonal_(0.0)
        hidden = self.decoder(self.pose(query_poses), memory, tgt_mask=alone, memory_key_padding_mask=padding)
        return torch.log_softmax(self.out(hidden), dim=-1)


def kl_loss(log_probs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """KL(C || C_hat) per query: (..., K) log C_hat and C -> (...)."""
    safe = torch.where(targets > 0, targets, torch.ones_like(targets))
    return (targets * (torch.log(safe) - log_probs)).sum(dim=-1)
