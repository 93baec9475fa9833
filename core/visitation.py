"""Ground-truth visitation tests for objects and landmark views (SPEC section 6, paper appendix).

These read the *true* pose and the *clean* depth; they feed ``info['objects_visited']`` and
``info['landmarks_visited']`` for metrics, oracles and the objects/landmarks-coverage rewards.
Both are vectorised over all objects / landmarks of a scene.
"""

from __future__ import annotations

import math

import numpy as np

from core.navgrid import NavGrid
from core.types import CameraSpec, Pose

# (max angle deg, max geodesic distance m, occlusion tolerance m or None) per map profile.
LANDMARK_CRITERIA: dict[str, tuple[float, float, float | None]] = {
    "avd-like": (30.0, 1.0, None),
    "mp3d-like": (20.0, 2.0, 0.5),
}


def objects_in_view(*, centers: np.ndarray, sizes: np.ndarray, pose: Pose, depth: np.ndarray,
                    camera: CameraSpec, floor_z: float = 0.0, max_distance: float = 3.0,
                    max_angle_deg: float = 60.0, depth_tolerance: float = 0.3,
                    reference: str = "centre") -> np.ndarray:
    """Boolean (N,) mask of objects visited from ``pose`` under the paper's four criteria.

    ``d`` is the Euclidean distance camera -> object centre and ``theta`` the angle between the
    optical axis and that ray; the object is visited when ``d < max_distance``, ``theta <=
    max_angle_deg``, the centre projects inside the image and ``|depth[pixel] - d cos(theta)| <
    depth_tolerance``. With ``reference='box-entry'`` the expected depth is where the central ray
    enters the object's box instead of the centre itself (large objects; not the paper default).
    """
    n = len(centers)
    if n == 0:
        return np.zeros(0, bool)
    centers = np.asarray(centers, np.float64).reshape(n, 3)
    ch, sh = math.cos(pose.heading), math.sin(pose.heading)
    cam_z = floor_z + camera.height_m
    dx, dy, dz = centers[:, 0] - pose.x, centers[:, 1] - pose.y, centers[:, 2] - cam_z
    fwd = ch * dx + sh * dy
    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
    # Distance and angle first: most steps no object passes, and the rest costs ~20 numpy calls.
    ok = (dist < max_distance) & (fwd > 1e-6) & (fwd >= dist * math.cos(math.radians(max_angle_deg)))
    if not ok.any():
        return ok
    fx, fy, cx, cy = camera.intrinsics()
    left = -sh * dx + ch * dy
    safe = np.where(ok, fwd, 1.0)
    u = np.rint(cx - left * fx / safe)
    v = np.rint(cy - dz * fy / safe)
    ok &= (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    if not ok.any():
        return ok
    cos_t = fwd / np.maximum(dist, 1e-9)
    d = np.asarray(depth, np.float32).reshape(camera.height, camera.width)
    ui = np.where(ok, u, 0).astype(np.int64)
    vi = np.where(ok, v, 0).astype(np.int64)
    measured = d[vi, ui].astype(np.float64)
    expected = fwd
    if reference == "box-entry":
        # Slab test of the camera->centre ray against the object's axis-aligned box.
        rel = np.stack([dx, dy, dz], 1)
        half = np.asarray(sizes, np.float64).reshape(n, 3) / 2.0
        with np.errstate(divide="ignore", invalid="ignore"):
            ray = rel / np.maximum(dist, 1e-9)[:, None]
            t1 = np.nan_to_num((rel - half) / ray, nan=-np.inf)
            t2 = np.nan_to_num((rel + half) / ray, nan=-np.inf)
        t_near = np.clip(np.minimum(t1, t2).max(axis=1), 0.0, None)
        expected = np.minimum(fwd, t_near * cos_t)
    elif reference != "centre":
        raise ValueError(f"objects_in_view: reference must be 'centre' or 'box-entry', got {reference!r}")
    return ok & (measured > 0) & (np.abs(measured - expected) < depth_tolerance)


def landmarks_in_view(*, landmarks: np.ndarray, pose: Pose, navgrid: NavGrid, center_depth: float,
                      profile: str) -> np.ndarray:
    """Boolean (L,) mask of landmark views matched by ``pose``.

    ``landmarks`` is (L, 4): x, y, heading of the view and the depth along its central ray (so
    its point of focus is ``(x, y) + depth * (cos h, sin h)``). ``theta`` is the angle between
    the agent's heading and the direction to that focus point, ``d`` the geodesic distance between
    the two viewpoints; on mp3d-like profiles ``|d1 - d2|`` compares the agent's central-ray depth
    with its distance to the focus point, so a wall in between fails the test.
    """
    max_angle, max_d, occl_tol = LANDMARK_CRITERIA[profile]
    lm = np.asarray(landmarks, np.float64).reshape(-1, 4)
    if len(lm) == 0:
        return np.zeros(0, bool)
    fx = lm[:, 0] + lm[:, 3] * np.cos(lm[:, 2])
    fy = lm[:, 1] + lm[:, 3] * np.sin(lm[:, 2])
    to_f = np.arctan2(fy - pose.y, fx - pose.x)
    theta = np.abs(np.arctan2(np.sin(to_f - pose.heading), np.cos(to_f - pose.heading)))
    euclid = np.hypot(lm[:, 0] - pose.x, lm[:, 1] - pose.y)
    ok = (theta < math.radians(max_angle)) & (euclid < max_d)  # geodesic >= Euclidean
    if occl_tol is not None:
        d1 = center_depth if center_depth > 0 else np.inf
        ok &= np.abs(d1 - np.hypot(fx - pose.x, fy - pose.y)) < occl_tol
    for i in np.nonzero(ok)[0]:  # few candidates pass the cheap tests; geodesics only for them
        ok[i] = navgrid.geodesic_distance((lm[i, 0], lm[i, 1]), (pose.x, pose.y)) < max_d
    return ok
