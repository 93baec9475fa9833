"""Graph caches are keyed by their source's content (a regenerated AVD folder or scan gets a new
cache) and built by one process at a time (a file lock: a second worker waits and reuses it)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from backends.graph.avd_synthetic import write_synthetic_avd_scene
from backends.graph.backend import GraphBackend
from core.types import CameraSpec

CAM = CameraSpec(width=32, height=18, hfov_deg=90.0)
HERE = Path(__file__).parent


def test_regenerated_avd_folder_gets_a_new_cache(tmp_path):
    folder = write_synthetic_avd_scene(folder=tmp_path / "Home_001_1", nodes_xz=[(0.0, 0.0), (0.3, 0.0)])
    b = GraphBackend(camera=CAM, cache_dir=str(tmp_path / "cache"), source_backend="", progress=False)
    b.load(scene_id=f"avd:{folder}")
    assert b.view_graph.num_nodes == 2
    first = b.cache_path(scene_id=f"avd:{folder}")
    b.close()
    # The same folder, regenerated with three nodes: the old two-node graph must not be served.
    write_synthetic_avd_scene(folder=folder, nodes_xz=[(0.0, 0.0), (0.3, 0.0), (0.6, 0.0)])
    b = GraphBackend(camera=CAM, cache_dir=str(tmp_path / "cache"), source_backend="", progress=False)
    b.load(scene_id=f"avd:{folder}")
    assert b.view_graph.num_nodes == 3 and b.cache_path(scene_id=f"avd:{folder}") != first
    b.close()


WORKER = """
import sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
import backends.graph.backend as gb
from graph_fake_source import TwoRoomSource
from core.types import CameraSpec, MotionSpec

log, go = Path({log!r}), Path({go!r})
original = gb.build_from_source
def counted(**kw):
    with open(log, "a") as f:
        f.write("built\\n")
    return original(**kw)
gb.build_from_source = counted
cam = CameraSpec(width=16, height=12)
backend = gb.GraphBackend(camera=cam, source_backend=TwoRoomSource(camera=cam, motion=MotionSpec.avd_like()),
                          cache_dir={cache!r}, progress=False)
while not go.exists():
    time.sleep(0.01)
backend.load(scene_id="graph:tworooms/train-000")
print(backend.view_graph.num_nodes)
"""


@pytest.mark.slow  # 13 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_two_workers_never_build_the_same_cache(tmp_path):
    log, go = tmp_path / "builds.log", tmp_path / "go"
    code = textwrap.dedent(WORKER).format(tests=str(HERE), log=str(log), go=str(go), cache=str(tmp_path / "cache"))
    procs = [subprocess.Popen([sys.executable, "-W", "ignore", "-c", code], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]  # fmt: skip
    time.sleep(1.5)  # both imported and waiting
    go.touch()
    outs = [p.communicate(timeout=180) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err for _, err in outs]
    assert outs[0][0] == outs[1][0] and int(outs[0][0]) > 0  # both got the scene
    assert log.read_text().count("built") == 1  # ... and only one built it
