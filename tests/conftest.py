"""Fixtures shared by the whole suite.

The plugin-author fixtures (``explore_context``, ``explore_transitions``, ``explore_step_records``,
``explore_registry``, ``make_distribution``) come from the ``explore_conformance`` pytest plugin
(``core.testing.pytest_plugin``), active wherever explore-bench is installed, so third-party
suites get them too; the fixtures here are the project's own. Nothing in this file builds the
registry or imports a plugin at import (collection) time.

Markers (registered in pyproject.toml): ``slow`` for tests over 10 s on an idle core; the fast
lane is ``pytest -m "not slow" -n 2`` (see CONTRIBUTING.md).
"""

from __future__ import annotations

from typing import Any

import pytest


@pytest.fixture(scope="session")
def builtin_entries() -> list:
    """The registry's entries of the built-in plugins (distribution explore-bench), resolved;
    built on first use, once per worker."""
    from core.plugins import get_registry

    return [e for e in get_registry().entries(resolve=True) if e.distribution == "explore-bench"]


@pytest.fixture
def room_backend() -> Any:
    """``room_backend(layout="box", camera=..., motion=..., **geometry)``: a fresh
    ``core.testing.room_backend.SyntheticRoomBackend`` (32x32 camera and the default MotionSpec
    unless given), the one synthetic backend of the suite."""
    from core.testing.room_backend import SyntheticRoomBackend
    from core.types import CameraSpec, MotionSpec

    def make(layout: str = "synthetic", *, camera: CameraSpec | None = None, motion: MotionSpec | None = None,
             **geometry: Any) -> SyntheticRoomBackend:  # fmt: skip
        return SyntheticRoomBackend(camera=camera or CameraSpec(width=32, height=32), motion=motion or MotionSpec(),
                                    layout=layout, **geometry)  # fmt: skip

    return make
