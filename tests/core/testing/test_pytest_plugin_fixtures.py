"""The pytest11 plugin is active in this session and its fixtures hold the synthetic inputs."""

from core.plugins import Registry
from core.types import EpisodeContext, StepRecord, Transition


def test_fixtures_from_the_entry_point_plugin(explore_context, explore_transitions, explore_step_records,
                                              explore_registry, pytestconfig):  # fmt: skip
    assert pytestconfig.pluginmanager.has_plugin("explore_conformance")
    assert isinstance(explore_context, EpisodeContext) and explore_context.camera.width == 32
    assert len(explore_transitions) == 30 and isinstance(explore_transitions[0], Transition)
    assert [r.step for r in explore_step_records] == list(range(1, 31))
    assert isinstance(explore_step_records[0], StepRecord)
    assert isinstance(explore_registry, Registry)


def test_report_header_names_switches(pytestconfig, monkeypatch):
    from core.testing.pytest_plugin import pytest_report_header

    monkeypatch.setenv("EXPLORE_PLUGINS", "example")
    header = pytest_report_header(pytestconfig)
    assert (
        header.startswith("explore-bench 0.1.0 conformance plugin; switches: ") and "EXPLORE_PLUGINS=example" in header
    )
