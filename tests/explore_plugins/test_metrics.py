"""Visitation metrics: counts and fractions from hand-built steps, and the area normalisers on
the analytic box room (whose visible area is known in closed form)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.errors import ConfigError
from core.navgrid import NavGrid
from core.plugins import get_registry
from core.testing.room_backend import BoxRoomBackend
from core.types import CameraSpec, EpisodeContext, EpisodeSpec, MotionSpec, Pose, SceneObject, StepRecord
from explore_plugins.metrics.visitation import AreaVisited, LandmarksVisited, ObjectsVisited


def _context(
    *,
    navgrid=None,
    objects=(),
    landmarks=(),
    backend=None,
    motion=MotionSpec(),
    scene="s/a",
    camera=CameraSpec(),
    profile="mp3d-like",
):
    if navgrid is None:
        navgrid = NavGrid(traversable=np.ones((4, 4), bool), origin=(0.0, 0.0), cell_size=0.5)
    return EpisodeContext(
        episode=EpisodeSpec(scene_id=scene, seed=0),
        camera=camera,
        motion=motion,
        map_profile=profile,
        max_steps=10,
        navgrid=navgrid,
        objects=tuple(objects),
        landmarks=tuple(landmarks),
        backend=backend,
    )


def _step(t, **info):
    info.setdefault("true_pose", Pose(1.0, 1.0, 0.0))
    return StepRecord(step=t, action=0, observation={}, info=info)


def test_all_three_are_registered_with_value_ranges():
    registry = get_registry()
    for mid, cls in (
        ("area-visited", AreaVisited),
        ("objects-visited", ObjectsVisited),
        ("landmarks-visited", LandmarksVisited),
    ):
        assert registry.get("metric", mid) is cls
        assert all(lo <= hi for lo, hi in cls.value_range.values())
        assert any(k.endswith("_fraction") and v == (0.0, 1.0) for k, v in cls.value_range.items())


def test_objects_visited_counts_the_union_and_its_fraction():
    objs = [SceneObject(instance_id=i, category="chair", center=(0, 0, 0), size=(1, 1, 1)) for i in (1, 2, 3, 4)]
    metric = ObjectsVisited()
    metric.reset(context=_context(objects=objs))
    assert metric.value() == {"objects_visited": 0.0, "objects_visited_fraction": 0.0}
    metric.update(step=_step(1, objects_visited=frozenset({1})))
    metric.update(step=_step(2, objects_visited=frozenset({1, 3})))
    assert metric.value() == {"objects_visited": 2.0, "objects_visited_fraction": 0.5}
    metric.reset(context=_context(objects=()))  # reset forgets; no objects -> fraction undefined
    assert metric.value()["objects_visited"] == 0.0 and math.isnan(metric.value()["objects_visited_fraction"])


def test_landmarks_visited_against_context_landmarks():
    metric = LandmarksVisited()
    assert LandmarksVisited.needs_landmarks
    metric.reset(context=_context(landmarks=[Pose(0, 0, 0)] * 3))
    metric.update(step=_step(1, landmarks_visited=frozenset({0, 2})))
    assert metric.value() == {"landmarks_visited": 2.0, "landmarks_visited_fraction": pytest.approx(2 / 3)}


def test_area_visited_reachable_normaliser_is_the_reachable_component_and_clipped():
    trav = np.zeros((10, 10), bool)
    trav[1:5, 1:5] = True  # 16 cells = 4 m^2 at 0.5 m, reachable from (1.0, 1.0)
    trav[7:9, 7:9] = True  # a separate island, not reachable: must not count
    grid = NavGrid(traversable=trav, origin=(0.0, 0.0), cell_size=0.5)
    metric = AreaVisited(normaliser="reachable", wall_margin_m=0.0)
    metric.reset(context=_context(navgrid=grid, motion=MotionSpec(agent_radius=0.0), scene="s/reach"))
    metric.update(step=_step(1, gt_seen_area=1.0))
    assert metric.value() == {"area_visited_m2": 1.0, "area_visited_fraction": 0.25}
    metric.update(step=_step(2, gt_seen_area=9.0))
    assert metric.value()["area_visited_fraction"] == 1.0  # the normaliser underestimates: clipped
    wider = AreaVisited(normaliser="reachable", wall_margin_m=0.5)  # dilated by one cell
    wider.reset(context=_context(navgrid=grid, motion=MotionSpec(agent_radius=0.0), scene="s/reach"))
    wider.update(step=_step(1, gt_seen_area=1.0))
    assert 0 < wider.value()["area_visited_fraction"] < 0.25


@pytest.mark.parametrize(
    "options, match",
    [
        ({"normaliser": "sweep"}, "expected one of none, reachable"),
        ({"wall_margin_m": -1.0}, "wall_margin_m: expected >= 0"),
    ],
)
def test_area_visited_rejects_bad_options(options, match):
    # The sweep normaliser is gone; the paper's best-oracle normalisation is the experiment's
    # ``normalise: best-oracle`` (tests/core/test_protocol.py).
    with pytest.raises(ConfigError, match=match):
        AreaVisited(**options)


def test_area_visited_reports_square_metres_only_by_default():
    metric = AreaVisited()
    metric.reset(context=_context())
    metric.update(step=_step(1, gt_seen_area=2.5))
    assert metric.value() == {"area_visited_m2": 2.5}


def test_area_visited_in_a_real_episode_is_monotone_and_bounded():
    from core.env import ExplorationEnv

    camera = CameraSpec(width=32, height=32)
    env = ExplorationEnv(
        backend=BoxRoomBackend(camera=camera, motion=MotionSpec.mp3d_like()),
        camera=camera,
        profile="mp3d-like",
        max_steps=40,
    )
    metric = AreaVisited(normaliser="reachable")
    obs, info = env.reset(seed=3, options={"scene_id": "box/test-000"})
    metric.reset(context=env.context)
    rng = np.random.default_rng(0)
    previous = 0.0
    for t in range(1, 41):
        obs, _, _, _, info = env.step(int(rng.integers(3)))
        metric.update(step=StepRecord(step=t, action=0, observation=obs, info=info))
        value = metric.value()
        assert value["area_visited_m2"] == info["gt_seen_area"] >= previous
        assert 0.0 < value["area_visited_fraction"] <= 1.0
        previous = value["area_visited_m2"]
    env.close()
