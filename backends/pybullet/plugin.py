"""Registers the ``pybullet`` scene backend with ExploreBench (entry point ``backends-pybullet``)."""

from __future__ import annotations

from backends.pybullet.backend import PyBulletBackend
from core import hookimpl


@hookimpl
def explore_register_backends(register):
    register(PyBulletBackend)
