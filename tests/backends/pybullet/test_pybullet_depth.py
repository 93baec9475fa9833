"""Rendered depth and instance masks of the PyBullet backend against ray casts on the same poses."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from backends.pybullet.backend import PyBulletBackend
from core.types import CameraSpec, MotionSpec, Pose


def _ray_depth(backend: PyBulletBackend, pose: Pose, cam: CameraSpec):
    """z-depth (0 where no hit within max_depth) and hit body ids (-1: none within 60 m) through
    every pixel centre."""
    fx, fy, cx, cy = cam.intrinsics()
    jj, ii = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    fwd, right, up = np.array([c, s, 0.0]), np.array([s, -c, 0.0]), np.array([0.0, 0.0, 1.0])
    dirs = fwd + ((jj - cx) / fx)[..., None] * right - ((ii - cy) / fy)[..., None] * up
    eye = np.array([pose.x, pose.y, cam.height_m])
    reach = 60.0  # beyond any house, so a miss means a hole; forward component 1: fraction * reach = z-depth
    ends = eye + dirs.reshape(-1, 3) * reach
    hits = []
    for k in range(0, len(ends), 4096):
        chunk = ends[k : k + 4096]
        hits += p.rayTestBatch([eye.tolist()] * len(chunk), chunk.tolist(), physicsClientId=backend.client_id)
    frac = np.array([h[2] for h in hits])
    body = np.array([h[0] for h in hits])
    depth = frac * reach
    depth = np.where((body >= 0) & (depth <= cam.max_depth), depth, 0.0).reshape(cam.height, cam.width)
    return depth, body.reshape(cam.height, cam.width)


@pytest.fixture(scope="module", params=["procedural-small/test-001", "procedural-large/test-000"])
def house(request):
    cam = CameraSpec()
    backend = PyBulletBackend(camera=cam, motion=MotionSpec.mp3d_like())
    backend.load(scene_id=request.param)
    yield backend, cam
    backend.close()


def test_depth_matches_ray_casts(house):
    backend, cam = house
    backend.reset(seed=3)
    rng = np.random.default_rng(0)
    fractions = []
    for _ in range(6):
        obs = backend.reset(seed=int(rng.integers(1 << 30)))
        pose = backend.true_pose()
        truth, body = _ray_depth(backend, pose, cam)
        assert (body >= 0).all(), "a ray left the closed house: its collision geometry has a hole"
        assert obs.depth.dtype == np.float32 and obs.depth.shape == (cam.height, cam.width)
        fractions.append(float(np.mean(np.abs(obs.depth - truth) < 0.02)))
    assert min(fractions) >= 0.99, fractions


def test_semantic_ids_match_hit_objects(house):
    backend, cam = house
    lut = backend._camera.lut
    ids = {o.instance_id for o in backend.objects()}
    seen = set()
    for seed in range(6):
        obs = backend.reset(seed=100 + seed)
        _, body = _ray_depth(backend, backend.true_pose(), cam)
        expected = lut[body + 1]
        assert np.mean(obs.semantic == expected) >= 0.98
        assert set(np.unique(obs.semantic)) <= ids | {0}
        seen |= set(np.unique(obs.semantic).tolist()) - {0}
    assert seen, "no object was seen from 6 random poses"


def test_depth_beyond_max_depth_is_invalid():
    cam = CameraSpec(max_depth=2.0)
    backend = PyBulletBackend(camera=cam, motion=MotionSpec())
    backend.load(scene_id="procedural-box/6x3")
    obs = backend.reset(pose=Pose(0.5, 1.5, 0.0))  # looking down the 6 m room: the far wall is > 2 m
    assert (obs.depth <= 2.0).all() and (obs.depth == 0).any() and (obs.depth > 0).any()
    centre = obs.depth[cam.height // 2, cam.width // 2]
    assert centre == 0.0
    backend.close()


def test_egl_renderer_matches_ray_casts_or_reports_why_not():
    """Where EGL is usable (a GPU, or Mesa's software EGL) it must render the same geometry as the
    ray casts; where it is not, asking for it must raise BackendCheckError, never crash."""
    from backends.pybullet.camera import egl_plugin_path
    from core.errors import BackendCheckError

    cam = CameraSpec(width=32, height=32)
    probe = p.connect(p.DIRECT)
    try:
        usable = (
            egl_plugin_path() is not None
            and p.loadPlugin(egl_plugin_path(), "_eglRendererPlugin", physicsClientId=probe) >= 0
        )
    finally:
        p.disconnect(probe)
    if not usable:
        with pytest.raises(BackendCheckError, match="egl"):
            PyBulletBackend(camera=cam, motion=MotionSpec(), renderer="egl")
        return
    backend = PyBulletBackend(camera=cam, motion=MotionSpec(), renderer="egl")
    backend.load(scene_id="procedural-small/test-001")
    for seed in range(2):
        obs = backend.reset(seed=seed)
        truth, body = _ray_depth(backend, backend.true_pose(), cam)
        assert np.mean(np.abs(obs.depth - truth) < 0.02) >= 0.98
        assert np.mean(obs.semantic == backend._camera.lut[body + 1]) >= 0.97
        assert obs.rgb.std() > 5
    backend.close()
