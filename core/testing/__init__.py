"""Conformance testing for ExploreBench plugins (built-in and third-party).

``parametrize_with_checks([MyReward])`` gives one pytest test per (plugin, check)::

    from core.testing import parametrize_with_checks

    @parametrize_with_checks([MyReward, (MyPolicy, {"bias": 0.1})])
    def test_conformance(plugin, check):
        check(plugin)

``run_checks(MyReward)`` runs the same checks without pytest (``explore check ID`` uses it), and
``core.testing.synthetic`` holds the seeded transitions, observations and step records the
checks use, for plugin authors' own tests. ``check_backend`` is the backend checker.
``write_distribution`` (and the ``make_distribution`` pytest fixture) writes a throw-away plugin
distribution that the registry finds like an installed one.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from core.testing.backend_checker import check_backend, check_observation
from core.testing.checks import CheckResult, CheckTarget, as_target, checks_for, run_checks
from core.testing.distributions import write_distribution
from core.testing.synthetic import (
    iter_step_records,
    make_batch,
    make_context,
    make_env_observation,
    make_observation,
    make_transitions,
)


def parametrize_with_checks(plugins: Iterable[Any]) -> Any:
    """A ``pytest.mark.parametrize("plugin, check", ...)`` over every check of every plugin.

    Items are plugin classes, ``(class, options)`` pairs or :class:`CheckTarget`; test ids read
    ``<plugin id>-<check name>`` (``smooth-coverage-check_reward_finite``), so ``pytest -k`` works.
    """
    import pytest  # only needed by test suites, not by `explore check`

    params, ids = [], []
    for item in plugins:
        target = as_target(item)
        for check in checks_for(target):
            params.append((target, check))
            ids.append(f"{target.label}-{check.__name__}")
    return pytest.mark.parametrize(("plugin", "check"), params, ids=ids)


__all__ = [
    "CheckResult",
    "CheckTarget",
    "check_backend",
    "check_observation",
    "checks_for",
    "iter_step_records",
    "make_batch",
    "make_context",
    "make_env_observation",
    "make_observation",
    "make_transitions",
    "parametrize_with_checks",
    "run_checks",
    "write_distribution",
]
