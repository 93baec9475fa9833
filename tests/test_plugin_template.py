"""The plugin template works as shipped: copied, pip-installed into a folder, found by ExploreBench
through its entry point, usable from an experiment file, and its own tests pass — with no change
to core."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from core.testing.distributions import write_distribution

TEMPLATE = Path(__file__).resolve().parents[1] / "plugin_template"

# A helper distribution supplying a backend and a policy, so the experiment file needs nothing
# from the built-in plugins (which other parts of the project provide).
HELPER = """
from core import hookimpl
from core.interfaces import Policy
from core.testing.room_backend import SyntheticRoomBackend

class HelperRoom(SyntheticRoomBackend):
    id = "helper-room"

class HelperForward(Policy):
    id = "helper-forward"
    def reset(self, *, context, seed):
        pass
    def act(self, *, observation, info):
        return 0

@hookimpl
def explore_register_backends(register):
    register(HelperRoom)

@hookimpl
def explore_register_policies(register):
    register(HelperForward)
"""

EXPERIMENT = """\
name: template-check
backend: helper-room
scenes: {ids: [synthetic/room-000]}
env: {profile: avd-like, max_steps: 20}
methods:
  - name: first-sight
    policy: helper-forward
    reward: {id: example-first-sight, options: {scale: 0.2, min_cells: 5}}
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    root = tmp_path_factory.mktemp("template")
    copy = root / "my-plugin"
    shutil.copytree(TEMPLATE, copy, ignore=shutil.ignore_patterns("*.egg-info", "build", "__pycache__"))
    site = root / "site"
    pip = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "--no-compile", "--target", str(site), str(copy)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert pip.returncode == 0, pip.stdout + pip.stderr
    write_distribution(site, dist="template-helper", module="template_helper", source=HELPER, version="0.0.1")
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXPLORE_")}
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    env["EXPLORE_CHECK_SYNTHETIC"] = "1"
    return copy, env


@pytest.mark.slow  # 37 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_installed_template_is_listed_and_usable(installed, tmp_path):
    _, env = installed
    listing = subprocess.run([sys.executable, "-m", "core", "plugins", "--format", "json"],
                             capture_output=True, text=True, env=env, timeout=120)  # fmt: skip
    assert listing.returncode == 0, listing.stderr
    (row,) = [r for r in json.loads(listing.stdout) if r["id"] == "example-first-sight"]
    assert (row["kind"], row["distribution"], row["version"], row["status"]) == (
        "reward",
        "explore-plugin-example",
        "0.1.0",
        "ok",
    )
    experiment = tmp_path / "exp.yaml"
    experiment.write_text(EXPERIMENT)
    validate = subprocess.run([sys.executable, "-m", "core", "validate", str(experiment)],
                              capture_output=True, text=True, env=env, timeout=120)  # fmt: skip
    assert validate.returncode == 0, validate.stderr
    assert "OK — experiment 'template-check'" in validate.stdout


@pytest.mark.slow  # 51 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_template_own_tests_pass(installed):
    copy, env = installed
    # Run from the copy but import the *installed* package (the src/ folder is not on sys.path).
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"],
                         cwd=copy, capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert " passed" in run.stdout and "failed" not in run.stdout
