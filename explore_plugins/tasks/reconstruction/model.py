"""The reconstruction transformer (paper appendix, "Reconstruction architecture"), and the ONE
function that puts poses into the model's frame.

Observation encoder: the image as its similarity to the K concept centroids (a linear map to the
model width) plus the pose through a 2-layer MLP. A transformer encoder (2 layers, 2 heads)
refines the memory; a transformer decoder (2 layers, 2 heads) is queried by the pose encoding
(the same MLP) of each query pose and predicts a distribution over the K concepts. Loss:
KL(C || C_hat) against the uniform distribution over the J nearest concepts.

Beyond the paper (docs/method.md, "Reconstruction: the seen-concepts prior"): with ``seen_prior``
the decoder's logits get ``a * log(l + eps) + b * log(h + eps)`` added. ``h`` is the histogram of
the J most similar concepts of the views in the memory (what exploration left behind); ``l`` is the
same histogram weighted, per query, by a kernel over the pose distance between the query and each
memory view (metres plus metres-per-radian of heading difference, learned bandwidth), i.e. what the
agent saw from about the query's pose; ``a``, ``b`` are learned. The transformer then learns where
each query departs from what was seen.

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
    seen_prior: bool = True  # add the log-histogram of the memory's concepts to the logits
    nearest_j: int = 3  # concepts per memory view in that histogram (the J of the targets)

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
        self.seen_prior = config.seen_prior
        self.nearest_j = min(config.nearest_j, config.concepts)
        if config.seen_prior:
            self.local_scale = nn.Parameter(torch.tensor(1.0))
            self.global_scale = nn.Parameter(torch.tensor(0.3))
            self.log_bandwidth = nn.Parameter(torch.tensor(float(np.log(0.5))))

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
        logits = self.out(hidden)
        if self.seen_prior:
            votes = concept_votes(similarities, padding, j=self.nearest_j)
            histogram = seen_histogram(votes)
            local = local_histogram(votes, padding, memory_poses, query_poses, bandwidth=self.log_bandwidth.exp())
            logits = (logits + self.local_scale * torch.log(local + PRIOR_EPS)
                      + self.global_scale * torch.log(histogram + PRIOR_EPS)[:, None, :])  # fmt: skip
        return torch.log_softmax(logits, dim=-1)


PRIOR_EPS = 0.01  # floor of the seen-concepts histogram, so an unseen concept stays possible


HEADING_M_PER_RAD = 1.0  # a heading difference of 1 rad weighs as much as 1 m in the pose kernel


def concept_votes(similarities: torch.Tensor, padding: torch.Tensor | None, *, j: int) -> torch.Tensor:
    """(B, T, K): 1/j on each memory view's ``j`` most similar concepts, 0 on padded slots."""
    top = similarities.topk(j, dim=-1).indices
    votes = torch.zeros_like(similarities).scatter_(-1, top, 1.0 / j)
    if padding is not None:
        votes = votes * (~padding).unsqueeze(-1).to(votes.dtype)
    return votes


def seen_histogram(votes: torch.Tensor) -> torch.Tensor:
    """(B, K) how often each concept is voted by the memory (rows sum to 1; uniform when empty)."""
    total = votes.sum(dim=1)
    count = total.sum(dim=-1, keepdim=True)
    return torch.where(count > 0, total / count.clamp(min=1e-9), torch.full_like(total, 1.0 / votes.shape[-1]))


def local_histogram(
    votes: torch.Tensor, padding: torch.Tensor | None, memory_poses: torch.Tensor, query_poses: torch.Tensor, *,
    bandwidth: torch.Tensor,
) -> torch.Tensor:  # fmt: skip
    """(B, Q, K) the memory's votes averaged with weights ``softmax(-cost / bandwidth)`` over the
    memory, ``cost`` = position distance (m) + HEADING_M_PER_RAD * heading difference (rad)
    between each query and memory pose code ``(x, y, cos h, sin h)``."""
    dxy = torch.cdist(query_poses[..., :2], memory_poses[..., :2])  # (B, Q, T)
    cos_dh = (query_poses[..., 2:] @ memory_poses[..., 2:].transpose(1, 2)).clamp(-1.0, 1.0)
    cost = dxy + HEADING_M_PER_RAD * torch.acos(cos_dh * (1.0 - 1e-6))  # (1 - 1e-6): acos's gradient at +-1
    logits = -cost / bandwidth
    if padding is not None:
        logits = logits.masked_fill(padding[:, None, :], float("-inf"))
    weights = torch.softmax(logits, dim=-1).nan_to_num(0.0)  # an empty memory: all weights 0
    local = weights @ votes
    empty = local.sum(dim=-1, keepdim=True) <= 0
    return torch.where(empty, torch.full_like(local, 1.0 / votes.shape[-1]), local)


def kl_loss(log_probs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """KL(C || C_hat) per query: (..., K) log C_hat and C -> (...)."""
    safe = torch.where(targets > 0, targets, torch.ones_like(targets))
    return (targets * (torch.log(safe) - log_probs)).sum(dim=-1)
