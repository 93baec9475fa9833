"""One exit code for one kind of failure, from every command: a checkpoint that is missing
(a wrong path or not trained yet) is a configuration error, exit 2, from `explore validate`,
`explore run` and `explore train` alike, whether it is a method's network, a task's model or a
reward's model; each message names the file, the key path and the fix (docs/errors.md, "Exit
codes")."""

from __future__ import annotations

import pytest
import yaml

from core.cli import EXIT_USAGE, main

BASE = {
    "name": "codes",
    "backend": {"id": "pybullet", "options": {}},
    "scenes": {"ids": ["procedural-box/3x3"]},
    "env": {"profile": "avd-like", "max_steps": 8},
    "methods": [{"name": "m", "policy": "random-actions"}],
    "metrics": ["area-visited"],
    "seeds": [0],
    "interval_steps": [8],
    "output": "out",
    "executor": {"type": "serial"},
}
TRAINED_LATER = "which does not exist; train it first (`explore train` on the file that trains it) or fix the path"
CASES = {
    "method-checkpoint": (
        {"methods": [{"name": "m", "policy": "learned", "checkpoint": "nope.pt"}]},
        "methods[0].checkpoint: method 'm' names checkpoint {dir}/nope.pt, " + TRAINED_LATER,
    ),
    "task-checkpoint": (
        {"tasks": [{"id": "view-localization", "options": {"checkpoint": "nope.pt"}}]},
        "tasks[0].options.checkpoint: task 'view-localization' names checkpoint {dir}/nope.pt, " + TRAINED_LATER,
    ),
    "reward-checkpoint": (
        {
            "methods": [
                {
                    "name": "m",
                    "policy": "learned",
                    "trainer": "ppo",
                    "reward": {"id": "reconstruction", "options": {"checkpoint": "nope.pt"}},
                }
            ]
        },  # fmt: skip
        "methods[0].reward.options.checkpoint: reward 'reconstruction' names checkpoint {dir}/nope.pt, "
        + TRAINED_LATER,
    ),
}


def _write(tmp_path, monkeypatch, extra) -> str:
    monkeypatch.chdir(tmp_path)  # option paths are read relative to the working folder, as the plugins do
    exp = {**BASE, **extra}
    (tmp_path / "exp.yaml").write_text(yaml.safe_dump(exp))
    return str(tmp_path / "exp.yaml")


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("command", ["validate", "run", "train"])
def test_a_missing_checkpoint_exits_2_from_every_command(case, command, tmp_path, monkeypatch, capsys):
    extra, expected = CASES[case]
    path = _write(tmp_path, monkeypatch, extra)
    code = main([command, path, *(["--no-progress"] if command == "run" else [])])
    err = capsys.readouterr().err
    assert code == EXIT_USAGE == 2, err
    assert err.startswith(f"explore {command}: error: {path}: " + expected.format(dir=tmp_path)), err
    assert "Traceback" not in err and not (tmp_path / "out" / "config.yaml").exists()


def test_untrained_method_and_untrained_task_both_stop_run_with_exit_2(tmp_path, monkeypatch, capsys):
    # A method with a trainer: valid (a note says what run will say), run refuses with exit 2.
    path = _write(tmp_path, monkeypatch, {"methods": [{"name": "m", "policy": "learned", "trainer": "ppo"}]})
    assert main(["validate", path]) == 0
    note = capsys.readouterr().err
    assert note.startswith(f"explore validate: note: {path}: methods[0]: method 'm' names trainer 'ppo' but has no "
                           "checkpoint for seed 0: run `explore train` on the experiment first")  # fmt: skip
    assert main(["run", path, "--no-progress"]) == 2
    assert f"explore run: error: {path}: methods[0]: method 'm' names trainer 'ppo'" in capsys.readouterr().err
    # A task with a trainer: validate already refuses (it builds the tasks), run too, both exit 2.
    path = _write(tmp_path, monkeypatch, {"tasks": [{"id": "view-localization", "trainer": "view-localization"}]})
    for command in ("validate", "run"):
        assert main([command, path, *(["--no-progress"] if command == "run" else [])]) == 2
        err = capsys.readouterr().err
        assert f"explore {command}: error: {path}: tasks[0] ('view-localization'): its model is not trained yet" in err


def test_the_missing_checkpoint_error_is_both_a_checkpoint_and_a_config_error():
    from core.errors import CheckpointError, ConfigError, ExploreError, MissingCheckpoint

    assert issubclass(MissingCheckpoint, CheckpointError) and issubclass(MissingCheckpoint, ConfigError)
    assert (MissingCheckpoint.exit_code, ConfigError.exit_code, CheckpointError.exit_code) == (2, 2, 1)
    assert ExploreError.exit_code == 1  # a corrupt checkpoint or a failed episode: exit 1
