"""The graph backend under the project's backend checker and inside ExplorationEnv."""

import warnings

import numpy as np
import pytest
from graph_fake_source import TwoRoomSource
from gymnasium.utils.env_checker import check_env

from backends.graph.backend import GraphBackend
from core.env import ExplorationEnv
from core.testing import check_backend
from core.types import CameraSpec, MotionSpec

CAM = CameraSpec(width=32, height=24)
SCENE = "graph:tworooms/train-000"


@pytest.fixture(scope="module")
def backend(tmp_path_factory):
    src = TwoRoomSource(camera=CAM, motion=MotionSpec.avd_like())
    b = GraphBackend(camera=CAM, source_backend=src, cache_dir=str(tmp_path_factory.mktemp("graph-env")))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b.load(scene_id=SCENE)
    yield b
    b.close()


def test_backend_checker_passes(backend):
    check_backend(backend, camera=CAM, motion=MotionSpec.avd_like(), scene_id=SCENE)


def test_scenes_wrap_the_source(backend):
    assert backend.scenes(split="val") == ["graph:tworooms/val-000"]


def test_exploration_env_on_graph(backend):
    env = ExplorationEnv(backend=backend, scenes=[SCENE], profile="avd-like", camera=CAM, max_steps=30)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=2)
    nodes = backend.view_graph.positions
    for t in range(30):
        obs, reward, terminated, truncated, info = env.step(t % 3 if t % 4 else 0)
        p = info["true_pose"]
        assert np.min(np.hypot(nodes[:, 0] - p.x, nodes[:, 1] - p.y)) < 1e-9  # always on a node
        assert obs["depth"].shape == (24, 32, 1) and np.isfinite(reward)
    assert truncated and info["gt_seen_area"] > 0
    env.close()
