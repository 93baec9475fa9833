"""The ``explore_conformance`` pytest plugin (pytest11 entry point of explore-bench).

Installed with ExploreBench, it is active in every pytest session of the environment, so a
plugin author's test suite gets, with no conftest: fixtures with the seeded synthetic inputs of
``core.testing.synthetic`` and the plugin registry, and a report-header line saying which
plugin switches (``EXPLORE_DISABLE_PLUGIN_AUTOLOAD``, ``EXPLORE_PLUGINS``) are in effect, since
they change what the registry holds. The checks themselves live in ``core.testing.checks`` so
``explore check`` runs them without pytest; use ``core.testing.parametrize_with_checks``.
"""

from __future__ import annotations

import os
from typing import Any

import pytest


def pytest_report_header(config: pytest.Config) -> str:
    from core import __version__

    switches = [f"{k}={os.environ[k]}" for k in ("EXPLORE_DISABLE_PLUGIN_AUTOLOAD", "EXPLORE_PLUGINS",
                                                 "EXPLORE_CHECK_SYNTHETIC") if os.environ.get(k)]  # fmt: skip
    return f"explore-bench {__version__} conformance plugin; switches: {', '.join(switches) or 'none'}"


@pytest.fixture
def explore_context() -> Any:
    """A seeded EpisodeContext in the synthetic room (avd-like profile, 32x32 camera)."""
    from core.testing.synthetic import make_context
    from core.types import CameraSpec

    return make_context(seed=0, camera=CameraSpec(width=32, height=32))


@pytest.fixture
def explore_transitions(explore_context: Any) -> list:
    """30 seeded Transitions of a random walk in ``explore_context``."""
    from core.testing.synthetic import make_transitions

    return make_transitions(count=30, seed=0, context=explore_context)


@pytest.fixture
def explore_step_records(explore_context: Any) -> list:
    """30 seeded StepRecords (env observation dicts + info, each with its own map snapshot)."""
    from core.testing.synthetic import iter_step_records

    return list(iter_step_records(count=30, seed=0, context=explore_context))


@pytest.fixture
def explore_registry() -> Any:
    """The registry of the installed plugins (built once per process; see get_registry)."""
    from core.plugins import get_registry

    return get_registry()


@pytest.fixture
def make_distribution(tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> Any:
    """``make_distribution(dist, source, version="0.1", entry_point=None) -> module name``: a
    fake installed plugin distribution (core.testing.distributions) on ``sys.path`` for this
    test; rebuild the registry afterwards with ``get_registry(refresh=True)`` or
    ``Registry(get_plugin_manager(...))``. Its modules are dropped from ``sys.modules`` at the end."""
    import itertools
    import sys

    from core.testing.distributions import write_distribution

    folder = tmp_path  # on sys.path for this test: modules written beside the distribution import too
    monkeypatch.syspath_prepend(str(folder))
    created: list[str] = []
    counter = itertools.count()

    def make(dist: str, source: str, *, version: str = "0.1", entry_point: str | None = None) -> str:
        module = f"fake_plugin_{next(counter)}_{dist.replace('-', '_')}"
        write_distribution(folder, dist=dist, module=module, source=source, version=version, entry_point=entry_point)
        created.append(module)
        return module

    yield make
    for module in created:
        sys.modules.pop(module, None)
