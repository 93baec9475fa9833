"""A failed run says so: exit 1, each distinct error once on stderr, ``--allow-partial``."""

from __future__ import annotations

import pytest
from reliab_site import installed, make_site, write

from core.outcome import run_outcome


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    with installed(make_site(tmp_path_factory.mktemp("site"))):
        yield


def run_main(capsys, *args):
    from core.cli import main

    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_run_where_every_episode_fails_exits_1_with_each_error_once(site, capsys, tmp_path):
    path = write(tmp_path, "- {name: boom, policy: reliab-boom}")
    code, out, err = run_main(capsys, "run", str(path), "--no-progress")
    assert code == 1, err
    assert "2 of 2 episode(s) failed (1 distinct error):" in err
    assert err.count("RuntimeError: policy exploded at step 3") == 1
    assert "in 2 episode(s): boom on synthetic/room-000 (seed 0, episode 0), boom on" in err
    assert f"'error' fields of {tmp_path / 'out' / 'episodes.jsonl'}" in err and "--allow-partial" in err
    assert "Traceback" not in err


def test_allow_partial_exits_0_when_some_episodes_finished(site, capsys, tmp_path):
    path = write(tmp_path, "- {name: boom, policy: reliab-boom}\n- {name: fwd, policy: forward-action}")
    code, _, err = run_main(capsys, "run", str(path), "--no-progress")
    assert code == 1 and "2 of 4 episode(s) failed" in err
    code, _, err = run_main(capsys, "run", str(path), "--no-progress", "--allow-partial")
    assert code == 0 and "2 of 4 episode(s) failed" in err  # still listed


def test_allow_partial_still_fails_when_nothing_finished(site, capsys, tmp_path):
    path = write(tmp_path, "- {name: boom, policy: reliab-boom}")
    code, _, _ = run_main(capsys, "run", str(path), "--no-progress", "--allow-partial")
    assert code == 1


def test_successful_run_exits_0_and_prints_nothing_on_stderr(site, capsys, tmp_path):
    path = write(tmp_path, "- {name: fwd, policy: forward-action}")
    code, out, err = run_main(capsys, "run", str(path), "--no-progress")
    assert code == 0 and err == "" and "results:" in out


def test_an_attempt_missing_an_interval_reading_is_not_finished():
    def row(step, attempt="a", **extra):
        return {"method": "m", "scene_id": "s", "seed": 0, "episode": 0, "step": step, "attempt": attempt,
                "error": None, "metrics": {}} | extra  # fmt: skip

    assert run_outcome([row(4), row(8)], interval_steps=(4, 8)).finished == 1
    outcome = run_outcome([row(4)], interval_steps=(4, 8))
    assert outcome.finished == 0 and list(outcome.errors) == [
        "incomplete episode: readings at steps [4], expected [4, 8]"
    ]
