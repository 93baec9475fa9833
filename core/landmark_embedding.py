"""The visual-similarity embedding the landmark miner clusters views with (paper, Appendix G).

A small CNN maps an RGB view to a unit vector so that views of the same place look alike and
views of different places do not. It is trained *here*, contrastively, on views of the
procedural train scenes: two renders from pose-nearby viewpoints (within 0.15 m and 15 deg) are
a positive pair, every pose-far view of the batch a negative (NT-Xent loss, temperature 0.1).
The weights ship inside the package (``core/data/landmark_embedding.npz``, ~100 KB of float32
arrays, no pickle), so nothing downloads; ``benchmarks/train_landmark_embedding.py`` retrains
them. torch is imported with this module, which the miner loads only when it mines.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from core.errors import CheckpointError

EMBEDDING_FILE = Path(__file__).with_name("data") / "landmark_embedding.npz"
INPUT_PX = 64
EMBEDDING_DIM = 32


class ViewEmbeddingNet(nn.Module):
    """Four strided 3x3 convolutions (16-32-64-64), global average and max pooling, a linear map
    to ``EMBEDDING_DIM``, L2-normalised. Input (B, 3, 64, 64) floats in [0, 1]."""

    def __init__(self) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        widths = (3, 16, 32, 64, 64)
        for cin, cout in zip(widths[:-1], widths[1:]):
            layers += [nn.Conv2d(cin, cout, 3, stride=2, padding=1), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
        self.features = nn.Sequential(*layers)
        self.head = nn.Linear(2 * widths[-1], EMBEDDING_DIM)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.features(x - 0.5)
        pooled = torch.cat([f.mean(dim=(2, 3)), f.amax(dim=(2, 3))], dim=1)
        return nn.functional.normalize(self.head(pooled), dim=1)


def preprocess(rgb: np.ndarray) -> torch.Tensor:
    """(N, H, W, 3) uint8 views -> (N, 3, 64, 64) float tensor in [0, 1] (area resampling)."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 4 or rgb.shape[-1] != 3:
        raise ValueError(f"landmark embedding: expected (N, H, W, 3) RGB views, got shape {rgb.shape}")
    small = np.stack([cv2.resize(v, (INPUT_PX, INPUT_PX), interpolation=cv2.INTER_AREA) for v in rgb])
    return torch.from_numpy(np.ascontiguousarray(small)).permute(0, 3, 1, 2).float().div_(255.0)


def save_embedding(*, model: ViewEmbeddingNet, path: Path = EMBEDDING_FILE) -> None:
    """Write the weights as a plain ``.npz`` of arrays (no pickle, loadable without trust)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


@lru_cache(maxsize=2)
def load_embedding(path: Path = EMBEDDING_FILE) -> ViewEmbeddingNet:
    """The shipped (or given) embedding network, in eval mode."""
    if not path.is_file():
        raise CheckpointError(
            f"landmark embedding weights missing at {path}; they ship with the package "
            "(reinstall it, or retrain with `python benchmarks/train_landmark_embedding.py`)"
        )
    model = ViewEmbeddingNet()
    try:
        with np.load(path, allow_pickle=False) as data:
            state = {k: torch.from_numpy(np.array(data[k])) for k in data.files}
        model.load_state_dict(state)
    except (ValueError, KeyError, RuntimeError, OSError) as error:
        raise CheckpointError(f"landmark embedding {path}: not the expected weights ({error})") from error
    return model.eval()


def embedding_digest(path: Path = EMBEDDING_FILE) -> str:
    """Short content hash of the weights (part of the miner's cache key and of its records)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12] if path.is_file() else "missing"


def embed_views(rgb: np.ndarray, *, path: Path = EMBEDDING_FILE, batch: int = 256) -> np.ndarray:
    """(N, H, W, 3) uint8 views -> (N, EMBEDDING_DIM) float32 unit vectors."""
    model = load_embedding(path)
    x = preprocess(rgb)
    out = []
    with torch.no_grad():
        for start in range(0, len(x), batch):
            out.append(model(x[start : start + batch]))
    if not out:
        return np.zeros((0, EMBEDDING_DIM), np.float32)
    return torch.cat(out).numpy().astype(np.float32)


def contrastive_loss(*, a: torch.Tensor, b: torch.Tensor, far: torch.Tensor, temperature: float = 0.1) -> torch.Tensor:
    """NT-Xent over a batch of positive pairs ``(a[i], b[i])`` (unit vectors); ``far[i, j]`` says
    whether anchor ``i`` and view ``j`` are pose-far, i.e. a valid negative (pose-nearby views of
    other anchors are neither positive nor negative)."""
    z = torch.cat([a, b])  # (2B, D)
    n = a.shape[0]
    sim = z @ z.T / temperature
    far2 = far.repeat(2, 2).clone()
    idx = torch.arange(2 * n)
    partner = (idx + n) % (2 * n)
    allowed = far2.clone()
    allowed[idx, partner] = True  # the positive
    allowed[idx, idx] = False
    sim = sim.masked_fill(~allowed, float("-inf"))
    return nn.functional.cross_entropy(sim, partner)
