"""The ``explore`` command line, run as a subprocess against fake installed distributions."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from core.testing.distributions import write_distribution

FAKE_MODULE = """
import math
from core import hookimpl
from core.interfaces import Policy, Reward
from core.testing.room_backend import SyntheticRoomBackend

class CliBonus(Reward):
    id = "cli-bonus"
    def __init__(self, *, scale: float = 1.0):
        self.scale = scale
    def reset(self, *, context):
        self.seen = set()
    def __call__(self, *, transition):
        cell = (round(transition.estimated_pose.x / 0.5), round(transition.estimated_pose.y / 0.5))
        new = cell not in self.seen
        self.seen.add(cell)
        return self.scale * float(new)

class CliNaN(CliBonus):
    id = "cli-nan"
    def __call__(self, *, transition):
        return math.nan

class CliForward(Policy):
    id = "cli-forward"
    def reset(self, *, context, seed):
        pass
    def act(self, *, observation, info):
        return 0

class CliRoom(SyntheticRoomBackend):
    id = "cli-room"

@hookimpl
def explore_register_rewards(register):
    register(CliBonus)
    register(CliNaN)

@hookimpl
def explore_register_policies(register):
    register(CliForward)

@hookimpl
def explore_register_backends(register):
    register(CliRoom)
"""

EXPERIMENT = """\
name: cli-test
backend: cli-room
scenes: {ids: [synthetic/room-000]}
env: {profile: avd-like, max_steps: 20}
methods:
  - name: bonus
    policy: cli-forward
    reward: {id: %s, options: {scale: 0.5}}
interval_steps: [10, 20]
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """A folder holding two fake distributions: a working plugin and one that fails to import."""
    root = tmp_path_factory.mktemp("site")
    for dist, module, source in (
        ("fake-cli", "fake_cli_plugin", FAKE_MODULE),
        ("fake-broken", "fake_cli_broken", "raise ZeroDivisionError('boom at import')\n"),
    ):
        write_distribution(root, dist=dist, module=module, source=source, version="0.3")
    return root


def explore(*args: str, site: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if not k.startswith("EXPLORE_")}
    full_env["EXPLORE_CHECK_SYNTHETIC"] = "1"
    if site is not None:
        full_env["PYTHONPATH"] = os.pathsep.join([str(site), full_env.get("PYTHONPATH", "")])
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "core", *args], capture_output=True, text=True,
                          env=full_env, timeout=120)  # fmt: skip


def test_version_and_usage_errors():
    out = explore("--version")
    assert out.returncode == 0 and out.stdout.strip() == "explore 0.1.0 (explore-bench)"
    out = explore("frobnicate")
    assert out.returncode == 2 and "invalid choice: 'frobnicate'" in out.stderr


@pytest.mark.slow  # 37 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_plugins_lists_third_party_and_broken(site):
    out = explore("plugins", "--format", "json", site=site)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    mine = {r["id"]: r for r in rows if r["distribution"] == "fake-cli"}
    assert mine["cli-bonus"] == {"id": "cli-bonus", "kind": "reward", "distribution": "fake-cli", "version": "0.3",
                                 "plugin": "fake-cli", "status": "ok", "error": None}  # fmt: skip
    assert mine["cli-room"]["kind"] == "backend"
    (broken,) = [r for r in rows if r["distribution"] == "fake-broken"]
    assert broken["status"] == "broken" and "ZeroDivisionError: boom at import" in broken["error"]


def test_config_error_exits_2_with_message(site, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(EXPERIMENT % "cli-bonsu")
    out = explore("--debug", "validate", str(bad), site=site)
    assert out.returncode == 2
    assert (
        f"\nexplore validate: error: {bad}: methods[0].reward.id: unknown reward 'cli-bonsu'; "
        "did you mean 'cli-bonus'? Installed rewards: "
    ) in out.stderr
    assert "Traceback (most recent call last)" in out.stderr  # --debug shows it


def test_failed_check_exits_1(site):
    out = explore("check", "cli-nan", site=site)
    assert out.returncode == 1
    assert "  PASS check_id" in out.stdout
    assert "  FAIL check_reward_finite: reward 'cli-nan': __call__ should return a finite float, got nan" in out.stdout
    assert out.stdout.rstrip().endswith("4 check(s) failed")  # finite, reproducible, reset, after-update


# ----------------------------------------------------------------------------------------------
# The rest calls core.cli.main in this process: the registry (and the built-in plugins' imports)
# is then built once instead of once per subprocess.


@pytest.fixture(scope="module")
def in_process(site):
    from core.plugins import get_registry

    sys.path.insert(0, str(site))
    os.environ["EXPLORE_CHECK_SYNTHETIC"] = "1"
    get_registry(refresh=True)
    yield
    sys.path.remove(str(site))
    os.environ.pop("EXPLORE_CHECK_SYNTHETIC", None)
    get_registry(refresh=True)


def run_main(capsys, *args: str) -> tuple[int, str, str]:
    from core.cli import main

    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_validate_and_check_in_process(in_process, capsys, tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(EXPERIMENT % "cli-bonus")
    code, out, err = run_main(capsys, "validate", str(good))
    assert code == 0, err
    assert out.startswith(f"{good}: OK — experiment 'cli-test': 1 method(s)")
    code, out, err = run_main(capsys, "check", "cli-bonus")
    assert code == 0, out + err
    assert "  PASS check_reward_finite" in out and out.rstrip().endswith("all checks passed")
    code, out, err = run_main(capsys, "check", "cli-bonsu")
    assert code == 2 and "unknown plugin id 'cli-bonsu'; did you mean 'cli-bonus'?" in err
    assert "Traceback" not in err  # no traceback without --debug
    code, out, err = run_main(capsys, "check", "cli-bonus", "--options", '{"scale": 2.5}')
    assert code == 0 and "all checks passed" in out
    code, out, err = run_main(capsys, "check", "cli-bonus", "--options", '{"scael": 2.5}')
    assert (
        code == 2
        and "explore check --options.scael: unknown option for reward 'cli-bonus'; did you mean 'scale'?" in err
    )
    code, out, err = run_main(capsys, "check", "cli-bonus", "--kind", "metric")
    assert code == 2 and err.startswith("explore check: error: 'cli-bonus' is a reward, not a metric")


def test_plugins_table_in_process(in_process, capsys, monkeypatch):
    code, out, _ = run_main(capsys, "plugins")
    assert code == 0
    row = [line for line in out.splitlines() if "cli-bonus" in line][0]
    assert "reward" in row and "fake-cli" in row and "0.3" in row and "ok" in row
    assert "broken" in [line for line in out.splitlines() if "fake-broken" in line][0]


def test_missing_inputs_are_usage_errors(in_process, capsys, tmp_path):
    code, _, err = run_main(capsys, "run", str(tmp_path / "absent.yaml"))
    assert code == 2 and "cannot read the experiment file" in err
    code, _, err = run_main(capsys, "report", str(tmp_path / "no-run"))
    assert code == 2 and "expected a run folder" in err


def test_run_train_report_dispatch_to_runner(in_process, capsys, tmp_path, monkeypatch):
    import types

    calls = []
    fake = types.ModuleType("core.runner")
    fake.run_experiment = lambda experiment, *, registry=None, progress=True: (
        calls.append(("run", experiment.name, registry is not None, progress)) or tmp_path / "run-dir"
    )
    fake.train_experiment = lambda experiment, *, registry=None: calls.append(("train", experiment.name)) or {}
    monkeypatch.setitem(sys.modules, "core.runner", fake)
    good = tmp_path / "good.yaml"
    good.write_text(EXPERIMENT % "cli-bonus")
    code, out, err = run_main(capsys, "run", str(good), "--no-progress")
    assert code == 0, err
    assert out.strip() == f"results: {tmp_path / 'run-dir'}"
    assert run_main(capsys, "train", str(good))[0] == 0  # progress is not passed: it does not take it
    assert calls == [("run", "cli-test", True, False), ("train", "cli-test")]
    monkeypatch.setitem(sys.modules, "core.runner", None)  # the runner is not installed
    code, _, err = run_main(capsys, "run", str(good))
    assert (
        code == 1
        and err.strip() == "explore run: error: explore run needs core.runner, which is not part of this installation"
    )


def test_scenes_build_dispatches_to_the_graph_cache(in_process, capsys, monkeypatch):
    import types

    seen = []
    fake = types.ModuleType("backends.graph.cache")
    fake.add_build_arguments = lambda parser: parser.add_argument("scenes", nargs="*") and parser
    fake.cli_build = lambda args: seen.append(args.scenes) or 0
    monkeypatch.setitem(sys.modules, "backends.graph.cache", fake)
    assert run_main(capsys, "scenes", "build", "graph:a", "graph:b")[0] == 0
    assert seen == [["graph:a", "graph:b"]]
    code, out, _ = run_main(capsys, "plugins", "--bogus")
    assert code == 2
