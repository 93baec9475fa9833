"""The pybullet backend is registered through its entry point like any third-party plugin."""

from __future__ import annotations

from backends.pybullet.backend import PyBulletBackend
from core.plugins import get_registry


def test_registered_as_pybullet():
    registry = get_registry(refresh=True)
    assert "pybullet" in registry.ids("backend")
    assert registry.get("backend", "pybullet") is PyBulletBackend
