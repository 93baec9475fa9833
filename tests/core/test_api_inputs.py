"""API calls with bad input: reset seeds are checked like step actions; PyBullet's C banner
stays off stdout so machine-read output parses."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from core.env import ExplorationEnv
from core.errors import ConfigError
from core.testing.room_backend import SyntheticRoomBackend
from core.types import CameraSpec, MotionSpec


def _env():
    return ExplorationEnv(backend=SyntheticRoomBackend(camera=CameraSpec(width=16, height=16), motion=MotionSpec()),
                          scenes=["synthetic/room-000"], max_steps=5,
                          camera=CameraSpec(width=16, height=16))  # fmt: skip


def test_reset_accepts_numpy_integer_seeds_like_python_ints():
    env = _env()
    a, _ = env.reset(seed=np.int64(3))
    b, _ = env.reset(seed=3)
    assert all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize(("seed", "expected"), [
    (True, "reset() expects seed=None or a non-negative int, got True of type bool"),
    (np.bool_(False), "of type bool"),
    (2.5, "got 2.5 of type float"),
    ("3", "got '3' of type str"),
    (-1, "reset() expects a non-negative seed, got -1"),
], ids=["bool", "numpy-bool", "float", "string", "negative"])  # fmt: skip
def test_reset_refuses_seeds_that_are_not_integers(seed, expected):
    with pytest.raises(ConfigError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        _env().reset(seed=seed)


def _stdout_of(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.slow  # 12 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_pybullet_banner_does_not_reach_stdout():
    code = (
        "from backends.pybullet.backend import PyBulletBackend\n"
        "b = PyBulletBackend(); b.load(scene_id='procedural-box/2x2'); b.close()\n"
        "import json; print(json.dumps({'ok': True}))\n"
    )
    assert json.loads(_stdout_of(code)) == {"ok": True}


@pytest.mark.slow  # 54 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_plugins_json_on_stdout_parses():
    rows = json.loads(
        _stdout_of("import sys; from core.cli import main; sys.exit(main(['plugins', '--format', 'json']))")
    )
    assert {"pybullet", "graph", "random-actions"} <= {r["id"] for r in rows}
