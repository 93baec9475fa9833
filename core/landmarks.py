"""Landmark views of a scene, mined as in the paper (Appendix G, "Automatically mining landmarks").

Landmarks are viewpoints that look like nothing elsewhere in the scene. The miner

1. samples ``n_samples`` views: a viewpoint graph's own views where the backend has a finite set
   (:meth:`core.interfaces.SceneBackend.candidate_views`, e.g. AVD scans), else random navigable
   poses with random headings, rendered with ``backend.render(pose=)`` (the agent does not move);
2. embeds their RGB with the visual-similarity network trained here on procedural train scenes
   (:mod:`core.landmark_embedding`; no semantics needed, so real AVD scans work);
3. clusters the embeddings with K-means (``scipy.cluster.vq.kmeans2``, k-means++ seeding);
4. keeps the clusters whose views have a low spatial variance of (x, y, z), i.e. similar views
   occur in one place only (:func:`select_clusters`), sorted by that variance;
5. takes from each kept cluster its most typical view (nearest its centroid) with a valid depth
   on the central ray: that view is the landmark (its pose and point of focus feed the
   landmarks-visited test of :func:`core.visitation.landmarks_in_view`).

Results are cached per backend instance, scene id, seed, miner settings and embedding weights.
Per episode (:func:`episode_landmarks`) the set is the scene's landmarks reachable from the start
pose, so an oracle can visit every one and the fraction's denominator is fair.
"""

from __future__ import annotations

import math
import warnings
import weakref
from dataclasses import dataclass

import numpy as np

from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import Pose


@dataclass(frozen=True)
class LandmarkView:
    """A landmark view: its pose, the depth along its central ray, its cluster and that cluster's
    spatial variance (m^2, the sum of the variances of x, y and z of its views)."""

    pose: Pose
    focus_depth: float
    cluster: int
    spread_m2: float

    def as_row(self) -> tuple[float, float, float, float]:
        return (self.pose.x, self.pose.y, self.pose.heading, self.focus_depth)


@dataclass(frozen=True)
class MinerSettings:
    """How landmarks are mined (defaults for the 84x84 views of both profiles)."""

    n_samples: int = 200
    """Views sampled per scene."""
    n_clusters: int | None = None
    """K of K-means; default ``n_samples // 8`` (about 8 views per cluster)."""
    max_variance_m2: float = 1.0
    """Keep clusters whose views' (x, y, z) variance (summed over axes) is below this; 1 m^2 is
    about the spread of views within 1.4 m of a point."""
    min_cluster_size: int = 2
    """A singleton cluster has no spread to measure; it is not a landmark."""
    max_landmarks: int = 25
    """At most this many landmarks per scene (the lowest-variance clusters)."""


# Per backend instance (a scene id names one scene only within its backend's configuration), then
# per scene id, seed, settings and embedding weights.
_CACHE: weakref.WeakKeyDictionary[SceneBackend, dict[tuple, tuple[LandmarkView, ...]]] = weakref.WeakKeyDictionary()


def select_clusters(
    *, positions: np.ndarray, labels: np.ndarray, max_variance_m2: float, min_size: int = 2
) -> list[tuple[int, float]]:
    """``(cluster, variance)`` of the clusters to keep, lowest variance first.

    ``positions`` (N, 3) are the views' (x, y, z); ``labels`` (N,) their cluster ids. A cluster's
    variance is ``trace(cov)`` of its members' positions (population variance); clusters with
    fewer than ``min_size`` members or a variance >= ``max_variance_m2`` are dropped: views that
    look alike in several places of the scene are no landmark.
    """
    positions = np.asarray(positions, np.float64).reshape(-1, 3)
    labels = np.asarray(labels).reshape(-1)
    kept = []
    for cluster in np.unique(labels):
        members = positions[labels == cluster]
        if len(members) < min_size:
            continue
        variance = float(members.var(axis=0).sum())
        if variance < max_variance_m2:
            kept.append((int(cluster), variance))
    kept.sort(key=lambda cv: (cv[1], cv[0]))
    return kept


def _sample_poses(*, backend: SceneBackend, navgrid: NavGrid, n: int, rng: np.random.Generator) -> list[Pose]:
    views = backend.candidate_views()
    if views is not None:
        views = list(views)
        if len(views) <= n:
            return views
        return [views[i] for i in sorted(rng.choice(len(views), size=n, replace=False).tolist())]
    cells = np.argwhere(navgrid.traversable)
    if len(cells) == 0:
        return []
    picks = cells[rng.integers(len(cells), size=n)]
    headings = rng.uniform(-math.pi, math.pi, size=n)
    return [Pose(*navgrid.cell_to_world(int(r), int(c)), float(h)) for (r, c), h in zip(picks, headings)]


def mine_landmarks(
    *,
    backend: SceneBackend,
    navgrid: NavGrid,
    scene_id: str,
    seed: int,
    settings: MinerSettings = MinerSettings(),
) -> tuple[LandmarkView, ...]:
    """The scene's landmark views (see the module docstring); cached."""
    from core.landmark_embedding import embed_views, embedding_digest  # torch only when mining

    cache = _CACHE.setdefault(backend, {})
    key = (scene_id, seed, settings, embedding_digest())
    if key in cache:
        return cache[key]
    rng = np.random.default_rng(seed)
    poses = _sample_poses(backend=backend, navgrid=navgrid, n=settings.n_samples, rng=rng)
    k = settings.n_clusters or max(2, settings.n_samples // 8)
    if len(poses) < max(k, 2):
        cache[key] = ()
        return ()
    rgb, focus = [], []
    for pose in poses:
        obs = backend.render(pose=pose)
        rgb.append(np.asarray(obs.rgb, np.uint8))
        hh, ww = obs.depth.shape
        focus.append(float(obs.depth[hh // 2, ww // 2]))
    features = embed_views(np.stack(rgb)).astype(np.float64)
    from scipy.cluster.vq import kmeans2

    with warnings.catch_warnings():  # an empty cluster is fine: it simply holds no views
        warnings.simplefilter("ignore")
        centroids, labels = kmeans2(features, k, minit="++", seed=rng)
    positions = np.array([(p.x, p.y, navgrid.floor_z) for p in poses], np.float64)
    kept = select_clusters(
        positions=positions,
        labels=labels,
        max_variance_m2=settings.max_variance_m2,
        min_size=settings.min_cluster_size,
    )
    out: list[LandmarkView] = []
    focus_arr = np.asarray(focus)
    for cluster, variance in kept:
        members = np.flatnonzero((labels == cluster) & (focus_arr > 0))
        if members.size == 0:
            continue  # no member has a point of focus to look at
        typical = members[np.argmin(np.linalg.norm(features[members] - centroids[cluster], axis=1))]
        out.append(LandmarkView(pose=poses[typical], focus_depth=float(focus_arr[typical]), cluster=cluster,
                                spread_m2=variance))  # fmt: skip
        if len(out) >= settings.max_landmarks:
            break
    result = tuple(out)
    cache[key] = result
    return result


def episode_landmarks(
    *, landmarks: tuple[LandmarkView, ...], navgrid: NavGrid, start: Pose
) -> tuple[LandmarkView, ...]:
    """The episode's landmark set: the scene's landmarks whose viewpoint is reachable from
    ``start`` on the navigability grid (the paper's landmarks are ones an agent can visit)."""
    if not landmarks:
        return ()
    reach = navgrid.reachable_from(start.x, start.y)
    out = []
    for lm in landmarks:
        r, c = navgrid.world_to_cell(lm.pose.x, lm.pose.y)
        if navgrid.in_bounds(r, c) and reach[r, c]:
            out.append(lm)
    return tuple(out)
