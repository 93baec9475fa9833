"""Resume never loses a reading: an episode whose rows are torn or incomplete is re-run."""

from __future__ import annotations

import json

import pytest
from reliab_site import installed, make_site, write

from core.config import load_experiment
from core.results import EpisodeLog
from core.runner import run_experiment


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    with installed(make_site(tmp_path_factory.mktemp("site"))):
        yield


def _summary(run_dir):
    return (run_dir / "summary.csv").read_text()


@pytest.mark.parametrize("damage", ["incomplete", "torn"])
def test_resume_reruns_an_episode_with_missing_interval_rows(site, tmp_path, damage):
    path = write(tmp_path, "- {name: rnd, policy: random-actions}")
    run_dir = run_experiment(load_experiment(path), progress=False)
    full = _summary(run_dir)
    log = run_dir / "episodes.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    last = json.loads(lines[-1])
    assert (last["seed"], last["step"]) == (1, 8)
    # A crash in the middle of the last episode's append: its step-4 row survived, step 8 did not
    # (whole, or as a torn half line).
    tail = "" if damage == "incomplete" else lines[-1][: len(lines[-1]) // 2]
    log.write_text("".join(lines[:-1]) + tail)

    run_experiment(load_experiment(path), progress=False)
    rows = EpisodeLog(path=log).read()
    rerun = [r for r in rows if r["attempt"] != last["attempt"]]
    assert {(r["seed"], r["step"]) for r in rerun} == {(1, 4), (1, 8)}  # the whole episode again
    assert _summary(run_dir) == full  # no reading lost: the means are those of the full run
