"""The pybullet backend's bounded cache of built scenes: switching back to a kept scene is
cheap and gives the very frames, ground truth and motion a fresh build gives."""

from __future__ import annotations

import numpy as np
import pytest

from backends.pybullet.backend import PyBulletBackend
from core.errors import ConfigError
from core.types import Action, CameraSpec, MotionSpec

SCENES = ("procedural-small/test-000", "procedural-small/test-001", "procedural-small/test-002")


def _backend(cache: int) -> PyBulletBackend:
    return PyBulletBackend(camera=CameraSpec(width=32, height=32), motion=MotionSpec.avd_like(), scene_cache=cache)


def _episode(backend: PyBulletBackend, scene: str, seed: int) -> tuple:
    backend.load(scene_id=scene)
    frames = [backend.reset(seed=seed)]
    for action in (Action.MOVE_FORWARD, Action.TURN_LEFT, Action.MOVE_FORWARD, Action.TURN_RIGHT):
        frames.append(backend.step(action=int(action)))
    pose = backend.true_pose()
    return (
        np.stack([f.rgb for f in frames]), np.stack([f.depth for f in frames]), np.stack([f.semantic for f in frames]),
        backend.navigability().traversable.copy(), [o.instance_id for o in backend.objects()], (pose.x, pose.y, pose.heading),
    )  # fmt: skip


def _same(a: tuple, b: tuple) -> None:
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y


def test_kept_scenes_switch_back_bit_identically_and_the_cache_is_bounded(monkeypatch):
    fresh = {}
    for scene in SCENES:
        uncached = _backend(1)
        fresh[scene] = _episode(uncached, scene, seed=7)
        uncached.close()
    backend = _backend(2)
    try:
        first = backend.client_id
        _same(_episode(backend, SCENES[0], 7), fresh[SCENES[0]])
        _same(_episode(backend, SCENES[1], 7), fresh[SCENES[1]])
        assert backend.client_id != first  # the second scene was built in a client of its own
        import backends.pybullet.backend as module

        builds = []
        real_build = module.build_layout
        monkeypatch.setattr(module, "build_layout", lambda **kw: builds.append(kw) or real_build(**kw))
        backend.load(scene_id=SCENES[0])  # kept: a switch, no rebuild (its speed: benchmarks/bench_env.py)
        assert backend.client_id == first and builds == []
        _same(_episode(backend, SCENES[0], 7), fresh[SCENES[0]])
        # A third scene evicts the least recently used one (scene 1) and reuses its client.
        second = dict(backend._slots)[SCENES[1]]["_cid"]
        _same(_episode(backend, SCENES[2], 7), fresh[SCENES[2]])
        assert backend.client_id == second and set(backend._slots) == {SCENES[0]}  # scene 2 is saved on a switch
        _same(_episode(backend, SCENES[1], 7), fresh[SCENES[1]])  # rebuilt, still identical
        assert len({s["_cid"] for s in backend._slots.values()} | {backend.client_id}) == 2
    finally:
        backend.close()


def test_scene_cache_option_is_checked():
    with pytest.raises(ConfigError, match="'scene_cache' must be an integer >= 1, got 0"):
        _backend(0)
