"""Pose-pair sampling for training R and P (paper appendix, "Pairwise pose data sampling").

Pick a view x_i; cast its central ray to the point of focus (the centre pixel's depth); pick x_j
on a ray cast back from that point: ``d_j`` uniform in the profile's depth range, baseline
``beta`` uniform in [-90, 90] deg, x_j at ``focus - d_j (cos h_j, sin h_j)`` looking at the
focus (``h_j = h_i + beta``). The pair is kept when x_j is traversable and — after snapping to
a renderable view (graph backends) — still looks at the focus: its heading within
``aim_tolerance`` of the direction to it, its distance in range, and its own centre depth
agreeing with that distance within ``occlusion_m`` (so the focus is not hidden). Labels are
``(d_i, d_j, beta)`` of the snapped views. Negatives for R pair x_i with a random view at
least ``negative_min_m`` away.

A backend that renders a finite set of views (``SceneBackend.candidate_views``: a viewpoint
graph) has finitely many pairs the sampler can produce, so :func:`scene_pairs` takes them all
(:func:`enumerate_pairs`, the same acceptance rule over every view pair; docs/method.md) instead
of drawing a few per anchor. Pairs are indices into the scene's views, so a view shared by many
pairs is stored once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import Pose
from explore_plugins.tasks.scene_views import ViewSet, pose_snapper, render_views, sample_views
from explore_plugins.tasks.view_localization.geometry import focus_parameters, wrap

MAX_BASELINE_DEG = 90.0
_CHUNK = 256  # anchors per vectorised block of enumerate_pairs (memory: chunk x views)


@dataclass(frozen=True)
class PairSamplingConfig:
    """How pairs are drawn (defaults suit the avd-like graph: 30 deg views, 0.3 m hops)."""

    # depth of the point of focus (paper: AVD [1.5, 3] m, MP3D [1, 4] m; Profile.tasks.pair_depth_range_m)
    depth_range: tuple[float, float] = (1.5, 3.0)
    aim_tolerance_deg: float = 20.0
    occlusion_m: float = 0.4
    negative_min_m: float = 3.0
    tries_per_anchor: int = 30
    pairs_per_anchor: int = 2


@dataclass
class PairSet:
    """Pairs of one scene as indices into its views: ``rgb`` (V, H, W, 3) uint8 and ``depth`` (V,
    H, W) float32 metres; positives ``pair_i``, ``pair_j`` (N,) with ``labels`` (N, 3) ``(d_i,
    d_j, beta)`` of view j relative to view i; negatives ``negative_i``, ``negative_j`` (M,): far
    view pairs for R."""

    rgb: np.ndarray
    depth: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    labels: np.ndarray
    negative_i: np.ndarray
    negative_j: np.ndarray


def enumerate_pairs(
    views: ViewSet, *, anchors: np.ndarray, config: PairSamplingConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair (i in ``anchors``, j any view) that the sampler's acceptance rule keeps:
    ``(i (N,), j (N,), labels (N, 3))``, ordered by anchor then view (deterministic)."""
    lo, hi = config.depth_range
    tol, max_rel = math.radians(config.aim_tolerance_deg), math.radians(MAX_BASELINE_DEG)
    poses, centre = views.poses, views.centre_depth
    anchors = np.asarray(anchors, int)
    anchors = anchors[(centre[anchors] >= lo) & (centre[anchors] <= hi)]
    out_i, out_j, out_l = [], [], []
    for start in range(0, len(anchors), _CHUNK):
        ii = anchors[start : start + _CHUNK]
        d_i = centre[ii]
        focus = poses[ii, :2] + d_i[:, None] * np.column_stack([np.cos(poses[ii, 2]), np.sin(poses[ii, 2])])
        to_focus = focus[:, None, :] - poses[None, :, :2]  # (anchors, views, 2)
        dist = np.linalg.norm(to_focus, axis=-1)
        aim = np.abs(wrap(np.arctan2(to_focus[..., 1], to_focus[..., 0]) - poses[None, :, 2]))
        relative = wrap(poses[None, :, 2] - poses[ii, None, 2])
        keep = (dist >= lo) & (dist <= hi) & (aim <= tol) & (np.abs(relative) <= max_rel)
        keep &= np.abs(centre[None, :] - dist * np.cos(aim)) <= config.occlusion_m  # focus not hidden
        keep[np.arange(len(ii)), ii] = False  # the same view
        a, j = np.nonzero(keep)
        out_i.append(ii[a])
        out_j.append(j)
        out_l.append(np.column_stack([d_i[a], dist[a, j], relative[a, j]]))
    if not out_i:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3))
    return np.concatenate(out_i), np.concatenate(out_j), np.concatenate(out_l)


def far_negatives(poses: np.ndarray, *, min_m: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """For every view with one at least ``min_m`` away, one such view at random: ``(i, j)``."""
    neg_i, neg_j = [], []
    for start in range(0, len(poses), _CHUNK):
        block = np.linalg.norm(poses[start : start + _CHUNK, None, :2] - poses[None, :, :2], axis=-1)
        for row, dist in enumerate(block):
            far = np.flatnonzero(dist >= min_m)
            if len(far):
                neg_i.append(start + row)
                neg_j.append(int(far[rng.integers(len(far))]))
    return np.array(neg_i, int), np.array(neg_j, int)


def scene_pairs(
    *, backend: SceneBackend, navgrid: NavGrid, anchors: int, config: PairSamplingConfig, rng: np.random.Generator
) -> PairSet:
    """The loaded scene's training pairs: every acceptable pair of ``anchors`` random anchor
    views (all of them when fewer) with any view where the backend's views are finite, else
    :func:`sample_pairs`."""
    candidates = backend.candidate_views()
    if candidates is None:
        return sample_pairs(backend=backend, navgrid=navgrid, anchors=anchors, config=config, rng=rng)
    views = render_views(backend.render, list(candidates))
    chosen = np.arange(len(views)) if len(views) <= anchors else np.sort(rng.choice(len(views), anchors, replace=False))
    pair_i, pair_j, labels = enumerate_pairs(views, anchors=chosen, config=config)
    neg_i, neg_j = far_negatives(views.poses[chosen], min_m=config.negative_min_m, rng=rng)
    neg_i, neg_j = chosen[neg_i], chosen[neg_j]
    return PairSet(rgb=views.rgb, depth=views.depth, pair_i=pair_i, pair_j=pair_j, labels=labels,
                   negative_i=neg_i, negative_j=neg_j)  # fmt: skip


def sample_pairs(
    *, backend: SceneBackend, navgrid: NavGrid, anchors: int, config: PairSamplingConfig, rng: np.random.Generator
) -> PairSet:
    """Positive pairs (with labels) and as many negative pairs from the loaded scene, drawn with
    the paper's sampler (``pairs_per_anchor`` of ``tries_per_anchor`` tries per anchor view)."""
    snap = pose_snapper(backend)
    lo, hi = config.depth_range
    views = sample_views(backend=backend, navgrid=navgrid, count=anchors, rng=rng)
    tol = math.radians(config.aim_tolerance_deg)
    rgb, depth = list(views.rgb), list(views.depth)
    pair_i, pair_j, labels = [], [], []
    for n in range(len(views)):
        d_i = float(views.centre_depth[n])
        if not lo <= d_i <= hi:
            continue
        x, y, h = views.poses[n]
        focus = np.array([x + d_i * math.cos(h), y + d_i * math.sin(h)])
        found = 0
        for _ in range(config.tries_per_anchor):
            beta = math.radians(rng.uniform(-MAX_BASELINE_DEG, MAX_BASELINE_DEG))
            d_j = rng.uniform(lo, hi)
            h_j = h + beta
            px, py = focus[0] - d_j * math.cos(h_j), focus[1] - d_j * math.sin(h_j)
            if not navgrid.is_traversable(px, py):
                continue
            pose_j = snap(Pose(px, py, h_j))
            to_focus = focus - np.array([pose_j.x, pose_j.y])
            dist = float(np.linalg.norm(to_focus))
            aim = abs(float(wrap(math.atan2(to_focus[1], to_focus[0]) - pose_j.heading)))
            relative = abs(float(wrap(pose_j.heading - h)))
            if not (lo <= dist <= hi and aim <= tol and relative <= math.radians(MAX_BASELINE_DEG)):
                continue
            if np.hypot(pose_j.x - x, pose_j.y - y) < 1e-6 and relative < 1e-6:
                continue  # the same view
            obs = backend.render(pose=pose_j)
            view_depth = np.asarray(obs.depth, np.float32)
            centre = float(view_depth[view_depth.shape[0] // 2, view_depth.shape[1] // 2])
            if abs(centre - dist * math.cos(aim)) > config.occlusion_m:
                continue
            pair_i.append(n)
            pair_j.append(len(rgb))
            rgb.append(np.asarray(obs.rgb, np.uint8))
            depth.append(view_depth)
            labels.append(focus_parameters(views.poses[n], np.array([pose_j.x, pose_j.y, pose_j.heading]), focus))
            found += 1
            if found >= config.pairs_per_anchor:
                break
    # Negatives: far views of the same scene (paper: "random images that are far away").
    neg_i, neg_j = far_negatives(views.poses, min_m=config.negative_min_m, rng=rng)
    return PairSet(
        rgb=np.stack(rgb) if rgb else np.zeros((0, 1, 1, 3), np.uint8),
        depth=np.stack(depth) if depth else np.zeros((0, 1, 1), np.float32),
        pair_i=np.array(pair_i, int),
        pair_j=np.array(pair_j, int),
        labels=np.array(labels, np.float64).reshape(-1, 3),
        negative_i=neg_i,
        negative_j=neg_j,
    )
