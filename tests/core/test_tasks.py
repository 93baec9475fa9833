"""Tasks in the runner: the exploration record at each interval step, the views kept by
reference, acting after exploration, results beside the metrics, resume, and errors that name
the task and the scene (core/tasks.py, core/episode.py)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from core import hookimpl
from core.config import load_experiment
from core.errors import ConfigError, PluginValidationError, TaskUnavailable
from core.interfaces import Task
from core.plugins import Provenance, Registry, get_plugin_manager
from core.results import EpisodeLog
from core.runner import run_experiment
from core.tasks import check_task_values
from core.testing.room_backend import BoxRoomBackend


class RecordingTask(Task):
    """Keeps every record it is given; reports the record's length and the map's seen area."""

    id = "recording-task"
    needs_views = True
    seen: list = []

    def evaluate(self, *, record, scene, truth):
        RecordingTask.seen.append((record, scene, truth))
        return {"record_steps": float(record.steps), "record_seen_m2": record.occupancy.seen_area}


class WalkingTask(Task):
    """Respawns at p0, turns once and walks: what an acting task (PointNav) does."""

    id = "walking-task"
    poses: list = []

    def evaluate(self, *, record, scene, truth):
        scene.respawn()
        at_start = truth.agent_pose()
        scene.step(action=1)
        obs = scene.step(action=0)
        WalkingTask.poses.append((record.start_pose, at_start, truth.agent_pose()))
        return {"walked_m": math.hypot(truth.agent_pose().x - at_start.x, truth.agent_pose().y - at_start.y),
                "walk_depth_valid": float((obs.depth > 0).mean())}  # fmt: skip


class UnavailableTask(Task):
    id = "unavailable-task"

    def evaluate(self, *, record, scene, truth):
        raise TaskUnavailable(missing="landmark views (the scene has no annotations)")


class BadValueTask(Task):
    id = "bad-value-task"

    def evaluate(self, *, record, scene, truth):
        return {"score": "high"}


class NeedsFileTask(Task):
    id = "needs-file-task"

    def __init__(self, *, checkpoint: str = "model.pt") -> None:
        if not Path(checkpoint).exists():
            raise ConfigError(f"task 'needs-file-task' option checkpoint: no file {checkpoint}")

    def evaluate(self, *, record, scene, truth):
        return {"x": 1.0}


@hookimpl
def explore_register_backends(register):
    register(BoxRoomBackend)


@hookimpl
def explore_register_tasks(register):
    for cls in (RecordingTask, WalkingTask, UnavailableTask, BadValueTask, NeedsFileTask):
        register(cls)


@pytest.fixture(scope="module")
def registry() -> Registry:
    pm = get_plugin_manager()
    pm.register_plugin(sys.modules[__name__],
                       provenance=Provenance(name="task-tests", module=__name__, distribution="task-tests",
                                             version="1.0"))  # fmt: skip
    return Registry(pm)


def write_experiment(tmp_path: Path, **overrides) -> Path:
    config = {
        "name": "tasks",
        "backend": {"id": "box-room", "options": {"half_x": 2.0, "half_y": 1.5}},
        "scenes": {"ids": ["box/test-000"]},
        "env": {"profile": "mp3d-like", "max_steps": 8, "resolution": 32},
        "methods": [{"name": "random", "policy": "random-actions"}],
        "metrics": [{"id": "area-visited", "options": {"normaliser": "reachable"}}],
        "tasks": ["recording-task"],
        "seeds": [0],
        "episodes": 1,
        "interval_steps": [3, 8],
        "output": "run",
        "executor": {"type": "serial"},
    }
    config.update(overrides)
    path = tmp_path / "experiment.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def _rows(run_dir: Path) -> list[dict]:
    return EpisodeLog(path=run_dir / "episodes.jsonl").read()


def test_tasks_run_at_every_interval_step_on_the_record_cut_there(tmp_path, registry):
    RecordingTask.seen.clear()
    run_dir = run_experiment(load_experiment(write_experiment(tmp_path)), registry=registry, progress=False)
    rows = _rows(run_dir)
    assert [r["step"] for r in rows] == [3, 8] and all(r["error"] is None for r in rows)
    for row in rows:  # beside the metrics, in episodes.jsonl and in the summary
        assert row["metrics"]["record_steps"] == row["step"]
        assert "area_visited_m2" in row["metrics"]
    assert "### record_steps" in (run_dir / "summary.md").read_text()
    (r3, scene, truth3), (r8, _, truth8) = RecordingTask.seen
    assert (r3.steps, len(r3.estimated_poses), len(r3.actions), len(r3.collisions), len(r3.views)) == (3, 4, 3, 3, 4)
    assert (r8.steps, len(r8.estimated_poses), len(r8.views), len(truth8.true_poses)) == (8, 9, 9, 9)
    assert len(truth3.true_poses) == 4
    # The map is a snapshot per interval step, never the live map; it only grows.
    assert r3.occupancy is not r8.occupancy
    assert r3.occupancy.seen_area <= r8.occupancy.seen_area
    assert rows[0]["metrics"]["record_seen_m2"] == pytest.approx(r3.occupancy.seen_area)
    # Views are references to the same arrays at every T (no per-step copies), depth (H, W).
    assert all(a is b for a, b in zip(r3.views.rgb, r8.views.rgb))
    assert r8.views.rgb[0].shape == (32, 32, 3) and r8.views.depth[0].shape == (32, 32)
    assert r8.views.depth[0].dtype == np.float32
    # The record has no ground truth; the estimate starts at the true start pose.
    assert not any(hasattr(r8, name) for name in ("true_poses", "navgrid", "objects"))
    np.testing.assert_allclose(r8.estimated_poses[0], truth8.true_poses[0])
    assert scene.scene_id == "box/test-000" and scene.profile == "mp3d-like"


def test_views_are_not_kept_when_no_task_needs_them(tmp_path, registry):
    WalkingTask.poses.clear()
    run_dir = run_experiment(load_experiment(write_experiment(tmp_path, tasks=["walking-task"])),
                             registry=registry, progress=False)  # fmt: skip
    rows = _rows(run_dir)
    assert all(r["error"] is None for r in rows)
    # Respawned at p0 after exploration, then moved by its own steps (turn, forward).
    for p0, at_start, after in WalkingTask.poses:
        assert (at_start.x, at_start.y, at_start.heading) == pytest.approx((p0.x, p0.y, p0.heading))
        assert after != at_start
    assert all(r["metrics"]["walk_depth_valid"] > 0 for r in rows)


def test_task_results_are_deterministic_and_resume_skips_finished_episodes(tmp_path, registry):
    RecordingTask.seen.clear()
    path = write_experiment(tmp_path, tasks=["recording-task", "walking-task"])
    run_dir = run_experiment(load_experiment(path), registry=registry, progress=False)
    first = [r["metrics"] for r in _rows(run_dir)]
    calls = len(RecordingTask.seen)
    run_experiment(load_experiment(path), registry=registry, progress=False)
    assert len(RecordingTask.seen) == calls and len(_rows(run_dir)) == 2  # nothing re-run
    other = tmp_path / "again"
    other.mkdir()
    again = run_experiment(load_experiment(write_experiment(other, tasks=["recording-task", "walking-task"])),
                           registry=registry, progress=False)  # fmt: skip
    assert [r["metrics"] for r in _rows(again)] == first


def test_an_unavailable_task_fails_the_episode_naming_task_scene_and_what_is_missing(tmp_path, registry):
    run_dir = run_experiment(load_experiment(write_experiment(tmp_path, tasks=["unavailable-task"])),
                             registry=registry, progress=False)  # fmt: skip
    (row,) = _rows(run_dir)
    assert row["step"] is None and row["metrics"] == {}  # never a silent 0
    assert row["error"].startswith(
        "TaskUnavailable: task 'unavailable-task' cannot run on scene 'box/test-000': missing landmark views"
    )


def test_a_task_returning_a_non_number_fails_the_episode(tmp_path, registry):
    run_dir = run_experiment(load_experiment(write_experiment(tmp_path, tasks=["bad-value-task"])),
                             registry=registry, progress=False)  # fmt: skip
    (row,) = _rows(run_dir)
    assert "task 'bad-value-task' on scene 'box/test-000': value 'score' should be a number" in row["error"]


def test_a_task_that_cannot_be_built_fails_before_any_episode(tmp_path, registry):
    path = write_experiment(tmp_path, tasks=[{"id": "needs-file-task", "options": {"checkpoint": "nope.pt"}}])
    # The checkpoint option is checked with file and key path before the task is built.
    with pytest.raises(ConfigError, match=r"tasks\[0\]\.options\.checkpoint: .*nope\.pt, which does not exist"):
        run_experiment(load_experiment(path), registry=registry, progress=False)
    assert not (tmp_path / "run" / "episodes.jsonl").exists()


def test_check_task_values():
    assert check_task_values(task_id="t", scene_id="s", values={"a": 1, "b": np.float32(0.5)}) == {"a": 1.0, "b": 0.5}
    for bad in ({}, None, {"a": True}, {"a": float("inf")}, {3: 1.0}):
        with pytest.raises(PluginValidationError, match="task 't'"):
            check_task_values(task_id="t", scene_id="s", values=bad)


def test_task_unavailable_message_and_pickling():
    import pickle

    exc = TaskUnavailable(missing="a checkpoint", task="reconstruction", scene="graph:x")
    assert str(exc) == "task 'reconstruction' cannot run on scene 'graph:x': missing a checkpoint"
    assert str(pickle.loads(pickle.dumps(exc))) == str(exc)
