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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import Pose
from explore_plugins.tasks.scene_views import pose_snapper, sample_views
from explore_plugins.tasks.view_localization.geometry import focus_parameters, wrap

MAX_BASELINE_DEG = 90.0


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
class PairBatch:
    """Pairs of one scene: images (N, H, W, 3) uint8 each side; ``labels`` (N, 3) (d_i, d_j, beta)
    for positives; ``negatives`` (M, 2) indices into ``anchors``/``others`` rows of far pairs."""

    image_i: np.ndarray
    image_j: np.ndarray
    labels: np.ndarray
    negative_i: np.ndarray
    negative_j: np.ndarray


def sample_pairs(
    *, backend: SceneBackend, navgrid: NavGrid, anchors: int, config: PairSamplingConfig, rng: np.random.Generator
) -> PairBatch:
    """Positive pairs (with labels) and as many negative pairs from the loaded scene."""
    snap = pose_snapper(backend)
    lo, hi = config.depth_range
    views = sample_views(backend=backend, navgrid=navgrid, count=anchors, rng=rng)
    tol = math.radians(config.aim_tolerance_deg)
    img_i, img_j, labels = [], [], []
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
            depth = np.asarray(obs.depth)
            centre = float(depth[depth.shape[0] // 2, depth.shape[1] // 2])
            if abs(centre - dist * math.cos(aim)) > config.occlusion_m:
                continue
            img_i.append(views.rgb[n])
            img_j.append(np.asarray(obs.rgb, np.uint8))
            labels.append(focus_parameters(views.poses[n], np.array([pose_j.x, pose_j.y, pose_j.heading]), focus))
            found += 1
            if found >= config.pairs_per_anchor:
                break
    # Negatives: far views of the same scene (paper: "random images that are far away").
    neg_i, neg_j = [], []
    if len(views) > 1:
        dist = np.linalg.norm(views.poses[:, None, :2] - views.poses[None, :, :2], axis=-1)
        for n in range(len(views)):
            far = np.flatnonzero(dist[n] >= config.negative_min_m)
            if len(far):
                neg_i.append(n)
                neg_j.append(int(far[rng.integers(len(far))]))
    shape = (0, *views.rgb.shape[1:]) if len(views) else (0, 1, 1, 3)
    return PairBatch(
        image_i=np.stack(img_i) if img_i else np.zeros(shape, np.uint8),
        image_j=np.stack(img_j) if img_j else np.zeros(shape, np.uint8),
        labels=np.array(labels, np.float64).reshape(-1, 3),
        negative_i=views.rgb[np.array(neg_i, int)] if neg_i else np.zeros(shape, np.uint8),
        negative_j=views.rgb[np.array(neg_j, int)] if neg_j else np.zeros(shape, np.uint8),
    )
