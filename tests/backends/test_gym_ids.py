"""Gymnasium ids come from the backends' plugin modules, one per backend and profile; core
registers none."""

import importlib
import subprocess
import sys

import gymnasium
import pytest


@pytest.mark.slow  # 12 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_core_registers_no_gymnasium_id():
    code = "import gymnasium, core.env; print(sorted(i for i in gymnasium.registry if i.startswith('explore/')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_each_backend_plugin_registers_one_id_per_profile():
    pybullet = importlib.import_module("backends.pybullet.plugin")
    graph = importlib.import_module("backends.graph.plugin")
    assert set(graph.GYM_IDS) == {"explore/Graph-avd-like-v0", "explore/Graph-mp3d-like-v0"}
    assert {"explore/PyBullet-avd-like-v0", "explore/PyBullet-mp3d-like-v0"} <= set(pybullet.GYM_IDS)
    for env_id in graph.GYM_IDS + pybullet.GYM_IDS:
        spec = gymnasium.spec(env_id)
        assert spec.entry_point == "core.env:ExplorationEnv"
    assert gymnasium.spec("explore/Graph-avd-like-v0").kwargs["max_steps"] == 200  # avd-like training T_exp
    assert gymnasium.spec("explore/PyBullet-mp3d-like-v0").kwargs["max_steps"] == 500  # mp3d-like training T_exp


def test_the_graph_id_makes_an_env_over_the_graph_scenes():
    env = gymnasium.make("backends.graph.plugin:explore/Graph-avd-like-v0")
    base = env.unwrapped
    assert base.backend.id == "graph" and base.profile == "avd-like" and type(base.backend).has_views
    assert base.scenes and all(s.startswith("graph:procedural-small/train-") for s in base.scenes)
    env.close()
