"""The geometry of view localization (paper appendix, "View localization pipeline"), in numpy.

Frames follow core.types: a pose is (x, y, heading) with heading CCW from +x, and a pose
*relative* to a reference view is expressed in that view's frame: ``x`` forward along its
heading, ``y`` to its left. The pairwise pose predictor P predicts the distances ``d_i``, ``d_j``
of two views to their common point of focus and the baseline angle ``beta`` between them; the
relative pose of view j in view i's frame is then ``(d_i - d_j cos beta, -d_j sin beta, beta)``.
The view localizer composes such relative poses with the stored (estimated) poses of the
retrieved views and aggregates them with RANSAC; PSR@k scores the result.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import median_filter

PSR_RADII_M = (0.5, 1.0, 2.0)


def wrap(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return np.arctan2(np.sin(angle), np.cos(angle))


def relative_pose_from_focus(d_i: np.ndarray, d_j: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """(..., 3) pose of view j in view i's frame: ``(d_i - d_j cos beta, -d_j sin beta, beta)``."""
    d_i, d_j, beta = np.broadcast_arrays(np.asarray(d_i, float), np.asarray(d_j, float), np.asarray(beta, float))
    return np.stack([d_i - d_j * np.cos(beta), -d_j * np.sin(beta), wrap(beta)], axis=-1)


def relative_pose(reference: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(..., 3) ``pose`` expressed in the frame of ``reference`` (both (..., 3) world poses)."""
    reference, pose = np.asarray(reference, float), np.asarray(pose, float)
    dx, dy = pose[..., 0] - reference[..., 0], pose[..., 1] - reference[..., 1]
    c, s = np.cos(reference[..., 2]), np.sin(reference[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap(pose[..., 2] - reference[..., 2])], axis=-1)


def compose(reference: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """(..., 3) world pose of ``relative`` given in the frame of ``reference`` (inverse of
    :func:`relative_pose`): ``R_j dp + t_j`` of the paper."""
    reference, relative = np.asarray(reference, float), np.asarray(relative, float)
    c, s = np.cos(reference[..., 2]), np.sin(reference[..., 2])
    x = reference[..., 0] + c * relative[..., 0] - s * relative[..., 1]
    y = reference[..., 1] + s * relative[..., 0] + c * relative[..., 1]
    return np.stack([x, y, wrap(reference[..., 2] + relative[..., 2])], axis=-1)


def focus_parameters(pose_i: np.ndarray, pose_j: np.ndarray, focus_xy: np.ndarray) -> np.ndarray:
    """(..., 3) training labels ``(d_i, d_j, beta)`` of a view pair sharing the point of focus
    ``focus_xy``: the distances of both views to it and the heading of j relative to i."""
    pose_i, pose_j, focus_xy = (np.asarray(a, float) for a in (pose_i, pose_j, focus_xy))
    d_i = np.linalg.norm(focus_xy - pose_i[..., :2], axis=-1)
    d_j = np.linalg.norm(focus_xy - pose_j[..., :2], axis=-1)
    return np.stack([d_i, d_j, wrap(pose_j[..., 2] - pose_i[..., 2])], axis=-1)


def smoothed_scores(scores: np.ndarray, *, size: int = 3) -> np.ndarray:
    """The retrieval scores of the episodic memory, in step order, median-filtered over time."""
    scores = np.asarray(scores, float)
    if scores.size == 0:
        return scores
    return median_filter(scores, size=size, mode="nearest")


def select_retrievals(scores: np.ndarray, *, threshold: float, top_k: int) -> np.ndarray:
    """Indices of the ``top_k`` highest scores above ``threshold``, best first (maybe empty)."""
    scores = np.asarray(scores, float)
    keep = np.flatnonzero(scores > threshold)
    order = keep[np.argsort(-scores[keep], kind="stable")]
    return order[:top_k]


def ransac_position(points: np.ndarray, *, inlier_radius: float) -> np.ndarray | None:
    """A consensus (x, y) of candidate positions (K, 2): every candidate is tried as the
    hypothesis (K is small, so the search is exhaustive and deterministic), the one with most
    candidates within ``inlier_radius`` wins (ties: the earlier, i.e. better-retrieved, one) and
    the mean of its inliers is returned. None when there are no candidates."""
    points = np.asarray(points, float).reshape(-1, 2)
    if len(points) == 0:
        return None
    dist = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    inliers = dist <= inlier_radius
    best = int(np.argmax(inliers.sum(axis=1)))
    return points[inliers[best]].mean(axis=0)


def pose_success_rate(predicted: np.ndarray, true: np.ndarray, *, radius: float) -> float:
    """PSR@radius: the fraction of views whose predicted (x, y) lies within ``radius`` metres of
    the truth. A view without a prediction (NaN) counts as a failure."""
    predicted, true = np.asarray(predicted, float).reshape(-1, 2), np.asarray(true, float).reshape(-1, 2)
    if len(true) == 0:
        raise ValueError("pose_success_rate: no views to score")
    err = np.linalg.norm(predicted - true, axis=1)
    return float(np.mean(np.nan_to_num(err, nan=np.inf) <= radius))


def depth_scan(depth: np.ndarray, *, hfov_deg: float, max_depth: float, step: int = 2) -> np.ndarray:
    """(N, W', 2) horizontal depth scans of (N, H, W) z-depth images (metres) in each view's frame
    (x forward, y left): the points of the middle image row (the camera's height), every ``step``-th
    column; NaN where there is no reading (0) or it is at ``max_depth``."""
    depth = np.asarray(depth, np.float64)
    n, h, w = depth.shape
    z = depth[:, h // 2, ::step] if h % 2 else 0.5 * (depth[:, h // 2 - 1, ::step] + depth[:, h // 2, ::step])
    fx = (w / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
    left = -(np.arange(w)[::step] - (w - 1) / 2.0) / fx
    z = np.where((z > 0) & (z < max_depth - 1e-3), z, np.nan)
    return np.stack([z, z * left[None, :]], axis=-1)


def scan_residuals(reference: np.ndarray, query: np.ndarray, relative: np.ndarray, *, cap_m: float) -> np.ndarray:
    """(K, Hy) misfit of hypotheses: for each pair k, the reference view's scan (K, W, 2) moved into
    the frame of the query pose ``relative[k, h]`` (K, Hy, 3: the query in the reference's frame),
    against the query's scan (K, W, 2): the mean over the query's points of the distance to the
    nearest moved point, capped at ``cap_m`` (a point that sees what the other view does not costs
    the cap). NaN-free; a query scan with no points gives the cap."""
    relative = np.asarray(relative, np.float64)
    c, s = np.cos(relative[..., 2]), np.sin(relative[..., 2])  # (K, Hy)
    d = reference[:, None, :, :] - relative[..., None, :2]  # (K, Hy, W, 2) reference points minus the query's position
    moved_x = c[..., None] * d[..., 0] + s[..., None] * d[..., 1]
    moved_y = -s[..., None] * d[..., 0] + c[..., None] * d[..., 1]
    qx, qy = query[:, None, :, None, 0], query[:, None, :, None, 1]  # (K, 1, Wq, 1)
    gap = np.hypot(qx - moved_x[:, :, None, :], qy - moved_y[:, :, None, :])  # (K, Hy, Wq, Wr)
    nearest = np.fmin.reduce(np.where(np.isnan(gap), np.inf, gap), axis=-1)
    nearest = np.minimum(nearest, cap_m)
    valid = np.isfinite(query[:, None, :, 0])
    counted = np.where(valid, nearest, 0.0).sum(axis=-1)
    count = valid.sum(axis=-1)
    return np.where(count > 0, counted / np.maximum(count, 1), cap_m)
