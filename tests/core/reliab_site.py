"""A fake installed distribution for the reliability tests: a synthetic room backend, a policy
that raises mid-episode and one whose constructor rejects its option, registered through a
``*.dist-info`` on ``sys.path`` so ``explore`` (in process or as a subprocess) finds them."""

from __future__ import annotations

import os
import sys
import textwrap
from contextlib import contextmanager
from pathlib import Path

from core.testing.distributions import write_distribution

MODULE = '''
from core import hookimpl
from core.interfaces import Policy
from core.testing.room_backend import SyntheticRoomBackend


class ReliabRoom(SyntheticRoomBackend):
    id = "reliab-room"


class ReliabBoom(Policy):
    """Moves forward, raises at step 3."""
    id = "reliab-boom"
    def reset(self, *, context, seed):
        self.t = 0
    def act(self, *, observation, info):
        self.t += 1
        if self.t == 3:
            raise RuntimeError("policy exploded at step 3")
        return 0


class ReliabPicky(Policy):
    """A constructor that rejects a value its type allows."""
    id = "reliab-picky"
    def __init__(self, *, speed: float = 1.0):
        if speed > 2.0:
            raise ValueError(f"speed must be <= 2.0, got {speed}")
    def reset(self, *, context, seed):
        pass
    def act(self, *, observation, info):
        return 0


@hookimpl
def explore_register_backends(register):
    register(ReliabRoom)


@hookimpl
def explore_register_policies(register):
    register(ReliabBoom)
    register(ReliabPicky)
'''

EXPERIMENT = """\
name: reliab
backend: reliab-room
scenes: {ids: [synthetic/room-000]}
env: {profile: avd-like, max_steps: 8, resolution: 16}
methods:
%s
seeds: [0, 1]
interval_steps: [4, 8]
output: out
executor: {type: serial}
"""


def make_site(root: Path) -> Path:
    write_distribution(root, dist="fake-reliab", module="fake_reliab_plugin", source=MODULE)
    return root


@contextmanager
def installed(site: Path):
    """The fake distribution visible to this process's registry for the duration."""
    from core.plugins import get_registry

    sys.path.insert(0, str(site))
    get_registry(refresh=True)
    try:
        yield
    finally:
        sys.path.remove(str(site))
        sys.modules.pop("fake_reliab_plugin", None)
        get_registry(refresh=True)


def subprocess_env(site: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXPLORE_")}
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    return env


def write(tmp_path: Path, methods: str, **replace: str) -> Path:
    text = EXPERIMENT % textwrap.indent(textwrap.dedent(methods).strip(), "  ")
    for old, new in replace.items():
        text = text.replace(old, new)
    path = tmp_path / "experiment.yaml"
    path.write_text(text)
    return path
