"""Graph backends of one process share their open scenes (``shared_scenes``): a reset to a scene
loaded before reopens nothing, decoded views are shared, and ``close()`` frees the file."""

import warnings

import h5py
import numpy as np
import pytest
from graph_fake_source import TwoRoomSource

from backends.graph import backend as graph_backend
from backends.graph.backend import GraphBackend
from backends.graph.cache import SceneCache
from core.errors import ConfigError
from core.types import CameraSpec, MotionSpec

CAM = CameraSpec(width=32, height=24)
A, B, C = "graph:tworooms/train-000", "graph:tworooms/val-000", "graph:tworooms/test-000"


def make(folder, **kw):
    src = TwoRoomSource(camera=CAM, motion=MotionSpec.avd_like())
    return GraphBackend(camera=CAM, source_backend=src, cache_dir=str(folder), **kw)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shared-scenes")
    backend = make(folder, shared_scenes=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the two-room lattice has a detached island
        for scene in (A, B, C):
            backend.load(scene_id=scene)
    backend.close()
    return folder


@pytest.fixture
def opens(monkeypatch):
    """Counts SceneCache openings (validation and loading alike)."""
    count = {"n": 0}
    original = SceneCache.__init__

    def counting(self, **kw):
        count["n"] += 1
        original(self, **kw)

    monkeypatch.setattr(SceneCache, "__init__", counting)
    return count


def test_backends_share_a_scene_and_its_decoded_views(folder):
    first, second = make(folder), make(folder)
    first.load(scene_id=A)
    second.load(scene_id=A)
    assert first._cache is second._cache
    first.reset(seed=1)
    decoded = first._cache.decoded_views
    assert decoded >= 1
    second.reset(seed=1)  # the same view: already decoded by the other backend
    assert second._cache.decoded_views == decoded
    assert np.array_equal(first.render(pose=first.true_pose()).rgb, second.render(pose=second.true_pose()).rgb)
    first.close()
    second.close()


def test_going_back_to_a_scene_reopens_nothing_and_unshared_backends_reopen(folder, opens):
    backend = make(folder)
    for scene in (A, B, A, B, A):
        backend.load(scene_id=scene)
        backend.reset(seed=0)
    assert opens["n"] == 2 * 2  # A and B each validated and opened once
    backend.close()
    opens["n"] = 0
    own = make(folder, shared_scenes=0)
    for scene in (A, B, A):
        own.load(scene_id=scene)
    assert opens["n"] == 3 * 2
    own.close()


def test_the_bound_closes_the_least_recent_unused_scene(folder, opens):
    backend = make(folder, shared_scenes=2)
    for scene in (A, B, C):  # A falls out of the two kept
        backend.load(scene_id=scene)
    opens["n"] = 0
    backend.load(scene_id=B)
    assert opens["n"] == 0
    backend.load(scene_id=A)
    assert opens["n"] == 2
    backend.close()


def test_close_frees_the_file_and_a_changed_file_is_reopened(folder):
    first, second = make(folder), make(folder)
    first.load(scene_id=A)
    second.load(scene_id=A)
    path = first.cache_path(scene_id=A)
    first.close()
    assert second.reset(seed=2).rgb.shape == (24, 32, 3)  # still open for the other backend
    second.close()
    with h5py.File(path, "r+") as f:  # nobody holds it: writable again
        f.attrs["edited"] = 1
    again = make(folder)
    again.load(scene_id=A)
    assert not any(scene.users for scene in graph_backend._OPEN_SCENES.values() if scene is not again._scene)
    assert again._cache.path == path and again.reset(seed=2).rgb.shape == (24, 32, 3)
    again.close()


def test_shared_scenes_option_is_checked(folder):
    with pytest.raises(ConfigError, match="shared_scenes: expected an integer >= 0"):
        make(folder, shared_scenes=-1)
