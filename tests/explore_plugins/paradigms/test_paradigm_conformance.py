"""Every paradigm reward passes the conformance checks and is registered under its id."""

from core.plugins import get_registry
from core.testing import parametrize_with_checks
from explore_plugins.paradigms.plugin import REWARDS


@parametrize_with_checks(REWARDS)
def test_conformance(plugin, check):
    check(plugin)


def test_all_paradigms_are_registered():
    registry = get_registry()
    for cls in REWARDS:
        assert registry.get("reward", cls.id) is cls
