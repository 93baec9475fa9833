"""The process executor's fault handling: a worker killed mid-episode (by its pid) is replaced,
its episode is retried once and then recorded as failed with the cause; the run goes on.
Also the executor section's validation."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from fault_plugins import install_fake_distribution

from core.config import load_experiment
from core.errors import ConfigError
from core.plugins import get_registry
from core.results import EpisodeLog
from core.runner import run_experiment

TESTS_CORE = Path(__file__).parent


def experiment_file(tmp_path: Path, **overrides) -> Path:
    config = {
        "name": "faults",
        "backend": {"id": "box-room", "options": {"half_x": 2.0, "half_y": 1.5}},
        "scenes": {"ids": ["box/test-000"]},
        "env": {"profile": "mp3d-like", "max_steps": 8, "resolution": 32},
        "methods": [{"name": "random", "policy": "random-actions"}],
        "metrics": [{"id": "area-visited", "options": {"normaliser": "reachable"}}],
        "seeds": [0, 1],
        "episodes": 1,
        "interval_steps": [4, 8],
        "output": str(tmp_path / "run"),
        "executor": {"type": "process", "workers": 2},
    }
    config.update(overrides)
    path = tmp_path / "experiment.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


@pytest.fixture
def fault_plugins(tmp_path, monkeypatch):
    """The fault plugins installed for this process and its spawned workers."""
    install_fake_distribution(tmp_path / "site")
    monkeypatch.syspath_prepend(str(TESTS_CORE))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    get_registry(refresh=True)
    yield
    monkeypatch.undo()
    get_registry(refresh=True)


@pytest.mark.slow  # four worker processes start (two are killed): ~15-40 s on 2 busy cores
def test_killed_worker_is_retried_once_then_recorded_failed(tmp_path, fault_plugins):
    methods = [
        {"name": "dies-once", "policy": {"id": "killer-policy", "options": {"marker": str(tmp_path / "once"),
                                                                            "kill_times": 1}}},
        {"name": "dies-always", "policy": {"id": "killer-policy", "options": {"marker": str(tmp_path / "always"),
                                                                              "kill_times": 99}}},
        {"name": "random", "policy": "random-actions"},
    ]  # fmt: skip
    path = experiment_file(tmp_path, methods=methods, seeds=[0])
    run_dir = run_experiment(load_experiment(path), progress=False)
    rows = EpisodeLog(path=run_dir / "episodes.jsonl").read()
    by_method = {}
    for r in rows:
        by_method.setdefault(r["method"], []).append(r)
    # Killed on its first try, fine on the retry: its rows are complete.
    assert [r["step"] for r in by_method["dies-once"]] == [4, 8]
    assert all(r["error"] is None for r in by_method["dies-once"])
    assert (tmp_path / "once").read_text() == "2"
    # Killed on both tries (the first and its one retry): one failed row naming the cause.
    (failed,) = by_method["dies-always"]
    assert failed["step"] is None
    assert "died: killed by signal SIGKILL (tried 2 times)" in failed["error"]
    assert (tmp_path / "always").read_text() == "2"
    # The run went on: the other method's episode is there.
    assert [r["error"] for r in by_method["random"]] == [None, None]


@pytest.mark.slow  # 15 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_no_retry_when_retries_is_zero(tmp_path, fault_plugins):
    methods = [{"name": "dies-once", "policy": {"id": "killer-policy",
                                                "options": {"marker": str(tmp_path / "m"), "kill_times": 1}}}]  # fmt: skip
    path = experiment_file(tmp_path, methods=methods, seeds=[0], executor={"type": "process", "workers": 1,
                                                                           "retries": 0})  # fmt: skip
    rows = EpisodeLog(path=run_experiment(load_experiment(path), progress=False) / "episodes.jsonl").read()
    assert len(rows) == 1 and "(tried 1 times)" in rows[0]["error"]


@pytest.mark.parametrize(
    ("executor", "message"),
    [
        ({"type": "process", "adress": "x"}, r"executor\.adress: unknown key; did you mean 'address'\? \(allowed keys: type, workers"),
        ({"type": "process", "address": "10.0.0.1:6379"}, r"executor\.address: only used with executor type 'ray'"),
        ({"type": "ray", "cpus_per_episode": -1}, r"executor\.cpus_per_episode"),
        ({"type": "process", "retries": -1}, r"executor\.retries"),
    ],
)  # fmt: skip
def test_bad_executor_options_name_the_key(tmp_path, executor, message):
    with pytest.raises(ConfigError, match=message):
        load_experiment(experiment_file(tmp_path, executor=executor))
