"""Landmark views of a scene: a documented stand-in for the paper's landmark miner.

The paper (appendix) embeds many sampled views with a visual-similarity network, clusters them
with K-means and keeps clusters whose views have a low spread of (x, y, z): views that look like
nothing elsewhere in the scene. Without a trained similarity network we use the scene's instance
segmentation as the "appearance": a view's signature is the set of object instances covering at
least ``min_fraction`` of its pixels, and a view is a landmark when its signature is non-empty and
no other sampled view of the scene shares it. Views are sampled on the NavGrid with
``backend.render(pose=)`` (the agent does not move) and the result is cached per backend instance, scene id and seed.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import Pose


@dataclass(frozen=True)
class LandmarkView:
    """A landmark view: its pose, the depth along its central ray, the instances that make it unique."""

    pose: Pose
    focus_depth: float
    signature: frozenset[int]

    def as_row(self) -> tuple[float, float, float, float]:
        return (self.pose.x, self.pose.y, self.pose.heading, self.focus_depth)


# Per backend instance (a scene id names one scene only within its backend's configuration), then
# per scene id, seed and miner settings.
_CACHE: weakref.WeakKeyDictionary[SceneBackend, dict[tuple, tuple[LandmarkView, ...]]] = weakref.WeakKeyDictionary()


def mine_landmarks(
    *,
    backend: SceneBackend,
    navgrid: NavGrid,
    scene_id: str,
    seed: int,
    n_samples: int = 150,
    min_fraction: float = 0.03,
    max_landmarks: int = 25,
) -> tuple[LandmarkView, ...]:
    """Sample ``n_samples`` views, keep those whose instance signature is unique (see module doc)."""
    cache = _CACHE.setdefault(backend, {})
    key = (scene_id, seed, n_samples, min_fraction, max_landmarks)
    if key in cache:
        return cache[key]
    rng = np.random.default_rng(seed)
    cells = np.argwhere(navgrid.traversable)
    if len(cells) == 0:
        cache[key] = ()
        return ()
    picks = cells[rng.integers(len(cells), size=n_samples)]
    headings = rng.uniform(-math.pi, math.pi, size=n_samples)
    views: list[tuple[Pose, float, frozenset[int]]] = []
    for (r, c), h in zip(picks, headings):
        x, y = navgrid.cell_to_world(int(r), int(c))
        pose = Pose(x, y, float(h))
        obs = backend.render(pose=pose)
        if obs.semantic is None:  # a backend without instance ids cannot support this miner
            cache[key] = ()
            return ()
        ids, counts = np.unique(obs.semantic, return_counts=True)
        keep = (ids != 0) & (counts >= min_fraction * obs.semantic.size)
        hh, ww = obs.depth.shape
        focus = float(obs.depth[hh // 2, ww // 2])
        views.append((pose, focus, frozenset(int(i) for i in ids[keep])))
    signatures: dict[frozenset[int], int] = {}
    for _, _, sig in views:
        signatures[sig] = signatures.get(sig, 0) + 1
    unique = [
        LandmarkView(pose=p, focus_depth=f, signature=s) for p, f, s in views if s and signatures[s] == 1 and f > 0
    ]
    if len(unique) > max_landmarks:
        order = rng.permutation(len(unique))[:max_landmarks]
        unique = [unique[i] for i in sorted(order)]
    result = tuple(unique)
    cache[key] = result
    return result
