"""Registers the ``pybullet`` scene backend with ExploreBench (entry point ``backends-pybullet``),
and its gymnasium ids, one per profile: ``gymnasium.make("backends.pybullet.plugin:explore/
PyBullet-avd-like-v0")`` (small procedural flats) or ``...explore/PyBullet-mp3d-like-v0`` (large
procedural houses). ``explore/ProceduralHouse-v0`` / ``ProceduralHouseLarge-v0`` are the former
names of the two."""

from __future__ import annotations

from backends.pybullet.backend import PyBulletBackend
from core import hookimpl
from core.gym_registration import register_gym_envs

_SMALL = {"backend": "pybullet", "backend_options": {"scene_set": "procedural-small"},
          "scenes": ["procedural-small/train-*"], "profile": "avd-like"}  # fmt: skip
_LARGE = {"backend": "pybullet", "backend_options": {"scene_set": "procedural-large"},
          "scenes": ["procedural-large/train-*"], "profile": "mp3d-like"}  # fmt: skip
GYM_IDS = register_gym_envs({
    "explore/PyBullet-avd-like-v0": _SMALL,
    "explore/PyBullet-mp3d-like-v0": _LARGE,
    "explore/ProceduralHouse-v0": _SMALL,
    "explore/ProceduralHouseLarge-v0": _LARGE,
})  # fmt: skip


@hookimpl
def explore_register_backends(register):
    register(PyBulletBackend)
