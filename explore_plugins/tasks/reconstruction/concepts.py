"""Concepts for semantic reconstruction (paper Sec. 3.4 and appendix "Reconstruction pipeline").

A view's *feature* is a fixed colour-layout descriptor computed in this package (no network
weights to download; docs/method.md): the 4 x 4 block means of its RGB channels plus an 8-bin
histogram per channel, 72 numbers. Features are standardised with the training views' mean and
spread; *concepts* are the K-means centroids (K = 30 avd-like, 50 mp3d-like) of the standardised
features of uniformly sampled training views. The image encoder's output for a view is its
cosine similarity to every centroid; a query view's true concepts are its J = 3 nearest
centroids, each with probability 1/J.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.cluster.vq import kmeans2

NEAREST_J = 3
_BLOCKS = 4
_BINS = 8


def view_features(rgb: np.ndarray) -> np.ndarray:
    """(N, 72) float32 colour-layout descriptors of (N, H, W, 3) uint8 views (vectorised)."""
    rgb = np.asarray(rgb, np.uint8).reshape(-1, *np.shape(rgb)[-3:])
    n = len(rgb)
    if n == 0:
        return np.zeros((0, 3 * _BLOCKS * _BLOCKS + 3 * _BINS), np.float32)
    blocks = np.stack([cv2.resize(v, (_BLOCKS, _BLOCKS), interpolation=cv2.INTER_AREA) for v in rgb])
    layout = blocks.reshape(n, -1).astype(np.float32) / 255.0
    bins = (rgb.reshape(n, -1, 3) // (256 // _BINS)).astype(np.int64)  # (N, P, 3) in [0, 8)
    flat = bins + _BINS * np.arange(3)[None, None, :] + 3 * _BINS * np.arange(n)[:, None, None]
    hist = np.bincount(flat.ravel(), minlength=n * 3 * _BINS).reshape(n, 3 * _BINS).astype(np.float32)
    hist /= float(bins.shape[1])
    return np.concatenate([layout, hist], axis=1)


@dataclass(frozen=True)
class ConceptSpace:
    """Standardisation and K-means centroids of view features (stored in the checkpoint)."""

    mean: np.ndarray  # (F,)
    scale: np.ndarray  # (F,)
    centroids: np.ndarray  # (K, F), in standardised units

    @property
    def k(self) -> int:
        return int(self.centroids.shape[0])

    @classmethod
    def fit(cls, features: np.ndarray, *, k: int, seed: int) -> ConceptSpace:
        features = np.asarray(features, np.float64)
        if len(features) < k:
            raise ValueError(f"concept clustering: {len(features)} views are fewer than K = {k} concepts")
        mean = features.mean(axis=0)
        scale = features.std(axis=0) + 1e-6
        z = (features - mean) / scale
        centroids, _ = kmeans2(z, k, minit="++", seed=np.random.default_rng(seed), iter=30)
        return cls(mean=mean, scale=scale, centroids=centroids)

    def to_state(self) -> dict[str, list]:
        return {"mean": self.mean.tolist(), "scale": self.scale.tolist(), "centroids": self.centroids.tolist()}

    @classmethod
    def from_state(cls, state: dict[str, list]) -> ConceptSpace:
        return cls(*(np.asarray(state[k], np.float64) for k in ("mean", "scale", "centroids")))

    def standardise(self, features: np.ndarray) -> np.ndarray:
        return (np.asarray(features, np.float64) - self.mean) / self.scale

    def similarities(self, features: np.ndarray) -> np.ndarray:
        """(N, K) float32 cosine similarity of each view to each centroid (the image encoding)."""
        z = self.standardise(features)
        z /= np.linalg.norm(z, axis=1, keepdims=True) + 1e-9
        c = self.centroids / (np.linalg.norm(self.centroids, axis=1, keepdims=True) + 1e-9)
        return (z @ c.T).astype(np.float32)

    def ranked_concepts(self, features: np.ndarray) -> np.ndarray:
        """(N, K) concept indices of each view, nearest centroid first."""
        z = self.standardise(features)
        d = ((z[:, None, :] - self.centroids[None, :, :]) ** 2).sum(axis=-1)
        return np.argsort(d, axis=1, kind="stable")

    def targets(self, features: np.ndarray, *, j: int = NEAREST_J) -> np.ndarray:
        """(N, K) float32 ground truth: probability 1/J on each of the J nearest concepts."""
        nearest = self.ranked_concepts(features)[:, :j]
        out = np.zeros((len(nearest), self.k), np.float32)
        np.put_along_axis(out, nearest, 1.0 / j, axis=1)
        return out


def precision_at_k(scores: np.ndarray, targets: np.ndarray, *, k: int) -> float:
    """Mean over queries of |top-k predicted ∩ true concepts| / min(k, |true|).

    The denominator is ``min(k, J)`` rather than ``k`` so that predicting the true concepts
    scores 1 at every k (with J = 3 true concepts, plain |∩|/k could never exceed 3/k for k > 3;
    docs/method.md).
    """
    scores, targets = np.asarray(scores, float), np.asarray(targets, float)
    if len(scores) == 0:
        raise ValueError("precision_at_k: no queries to score")
    top = np.argsort(-scores, axis=1, kind="stable")[:, :k]
    true = targets > 0
    hits = np.take_along_axis(true, top, axis=1).sum(axis=1)
    return float(np.mean(hits / np.minimum(k, true.sum(axis=1)).clip(min=1)))
