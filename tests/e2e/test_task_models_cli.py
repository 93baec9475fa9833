"""End to end through the command line: an experiment whose tasks name trainers fails
`explore validate` before training (naming the task), `explore train` trains both task models
(resumable), then `explore validate` passes and `explore run` records both tasks' values."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.slow  # trains two tiny models and runs two graph episodes (~1 min)

SCENE = "graph:procedural-small/train-025"  # cached by the graph tests; used for training and evaluation


def explore(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("explore")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "core"]
    return subprocess.run(command + list(args), cwd=cwd, capture_output=True, text=True, timeout=600)


def _experiment() -> dict:
    return {
        "name": "tiny-task-models",
        "backend": {"id": "graph", "options": {"source_backend": "pybullet", "progress": False}},
        "scenes": {"ids": [SCENE]},
        "env": {"profile": "avd-like", "max_steps": 40},
        "methods": [{"name": "random-actions", "policy": "random-actions"}],
        "metrics": ["area-visited"],
        "tasks": [
            {
                "id": "view-localization",
                "options": {"threshold": 0.0},
                "trainer": {
                    "id": "view-localization",
                    "options": {
                        "scenes": 1,
                        "anchors_per_scene": 80,
                        "iterations": 2,
                        "batch_size": 8,
                        "image_px": 16,
                        "feature_dim": 16,
                    },
                },
            },
            {
                "id": "reconstruction",
                "trainer": {
                    "id": "reconstruction",
                    "options": {
                        "scenes": 1,
                        "views_per_scene": 60,
                        "episodes_per_scene": 1,
                        "iterations": 2,
                        "episodes_per_batch": 1,
                        "width": 8,
                    },
                },
            },
        ],  # fmt: skip
        "seeds": [0],
        "interval_steps": [20, 40],
        "output": "out",
        "executor": {"type": "serial"},
    }


def test_train_then_run_task_models(tmp_path: Path) -> None:
    (tmp_path / "exp.yaml").write_text(yaml.safe_dump(_experiment()))
    before = explore("validate", "exp.yaml", cwd=tmp_path)
    assert before.returncode == 2
    assert "tasks[0] ('view-localization'): its model is not trained yet" in before.stderr

    trained = explore("train", "exp.yaml", cwd=tmp_path)
    assert trained.returncode == 0, trained.stderr
    record = json.loads((tmp_path / "out" / "task-checkpoints.json").read_text())
    assert set(record) == {"view-localization", "reconstruction"}
    for task_id, path in record.items():
        assert Path(path).parent == tmp_path / "out" / "checkpoints" / "tasks" / task_id
        assert Path(path).name == "ckpt-000002.pt"
    again = explore("train", "exp.yaml", cwd=tmp_path)  # resumes: nothing left to train
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "out" / "task-checkpoints.json").read_text()) == record

    assert explore("validate", "exp.yaml", cwd=tmp_path).returncode == 0
    run = explore("run", "exp.yaml", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    rows = [json.loads(line) for line in (tmp_path / "out" / "episodes.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [20, 40] and all(r["error"] is None for r in rows)
    for row in rows:
        names = set(row["metrics"])
        assert {"view_localization_psr_0.5m", "view_localization_psr_1m", "view_localization_psr_2m"} <= names
        assert {f"reconstruction_precision_at_{k}" for k in range(1, 6)} <= names
        assert all(0.0 <= row["metrics"][n] <= 1.0 for n in names if n.startswith(("view_", "reconstruction_")))
