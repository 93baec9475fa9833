"""Procedural houses: seeded, sized per scene set, varied, connected, furnished, fast to build."""

from __future__ import annotations

import time

import numpy as np
import pytest

from backends.pybullet.backend import PyBulletBackend
from backends.pybullet.furniture import CATALOGUE
from backends.pybullet.navigability import largest_region, layout_navgrid
from backends.pybullet.procedural import box_room, generate_house
from backends.pybullet.scene_sets import SCENE_SETS, parse_scene_id, scene_ids
from backends.pybullet.textures import TEXTURE_KINDS, make_texture, texture_path
from core.types import CameraSpec, MotionSpec

MOTION = MotionSpec()


def _house(scene_id):
    ref = parse_scene_id(scene_id)
    return generate_house(seed=ref.seed, size=ref.size)


def test_split_sizes_and_ids():
    for name, splits in SCENE_SETS.items():
        for split, n in splits.items():
            ids = scene_ids(scene_set=name, split=split)
            assert len(ids) == n and len(set(ids)) == n and ids[0] == f"{name}/{split}-000"
    assert SCENE_SETS["procedural-small"] == {"train": 40, "val": 10, "test": 10}
    seeds = {
        parse_scene_id(s).seed for n in SCENE_SETS for sp in SCENE_SETS[n] for s in scene_ids(scene_set=n, split=sp)
    }
    assert len(seeds) == 105  # every scene is a different house


def test_same_id_same_house_different_ids_differ():
    a, b = _house("procedural-small/test-003"), _house("procedural-small/test-003")
    assert a.walls == b.walls and a.objects == b.objects and np.array_equal(a.room_map, b.room_map)
    c = _house("procedural-small/test-004")
    assert c.walls != a.walls


@pytest.mark.parametrize(
    "scene_set, lo, hi",
    [
        ("procedural-small", 20, 60),
        pytest.param("procedural-large", 100, 300, marks=pytest.mark.slow),  # 18 s, -n 2 on 2 busy cores
    ],
)
def test_houses_sized_varied_connected_and_furnished(scene_set, lo, hi):
    categories, l_shaped, kinds = set(), 0, set()
    ids = scene_ids(scene_set=scene_set, split="test") + scene_ids(scene_set=scene_set, split="val")[:2]
    for sid in ids:
        layout = _house(sid)
        assert lo <= layout.floor_area <= hi, (sid, layout.floor_area)
        assert 2.5 <= layout.ceiling_height <= 3.0
        grid = layout_navgrid(
            layout=layout, agent_radius=MOTION.agent_radius, step_height=MOTION.step_height, agent_height=1.5
        )
        region = largest_region(grid.traversable)
        # every room is reachable from the largest navigable region
        k = 2
        rooms = np.pad(np.kron(layout.room_map, np.ones((k, k), int)), 10, constant_values=-1)
        for room in layout.rooms:
            assert (region & (rooms == room.index)).any(), (sid, room)
        categories |= {o.category for o in layout.objects}
        kinds |= {r.kind for r in layout.rooms}
        l_shaped += any(len(r.rects) > 1 for r in layout.rooms) or bool((layout.room_map < 0).any())
        assert len(layout.doors) >= len(layout.rooms) - 1
        assert all(o.category in CATALOGUE for o in layout.objects)
    assert len(categories) >= 15, categories
    assert l_shaped >= 3 and {"kitchen", "living", "bedroom"} <= kinds


def test_small_houses_are_more_cluttered_than_large():
    def density(scene_set):
        objs = area = 0.0
        for sid in scene_ids(scene_set=scene_set, split="test")[:5]:
            h = _house(sid)
            objs += len(h.objects)
            area += h.floor_area
        return objs / area

    assert density("procedural-small") > 1.2 * density("procedural-large")


def test_large_houses_build_within_a_generous_cpu_budget(tmp_path):
    """The build time itself is a benchmark row (docs/benchmarks.md "PyBullet backend":
    0.22 s CPU for procedural-large/test-000 idle); here only a CPU-time bound 9x above it, which
    a busy machine does not stretch (the wall-clock bound of 2 s failed under load)."""
    backend = PyBulletBackend(
        camera=CameraSpec(), motion=MOTION, texture_dir=str(tmp_path), scene_set="procedural-large"
    )
    worst = 0.0
    for sid in backend.scenes(split="test")[:3]:
        t0 = time.process_time()
        backend.load(scene_id=sid)
        worst = max(worst, time.process_time() - t0)
    assert worst < 2.0, worst
    assert any(p.name.startswith("plaster") for p in tmp_path.iterdir())
    backend.close()


def test_box_room_layout():
    room = box_room(width=5.0, depth=4.0)
    assert room.floor_area == pytest.approx(20.0) and len(room.walls) == 4 and not room.objects
    with pytest.raises(ValueError):
        box_room(width=0.5, depth=4.0)


def test_textures_are_deterministic_and_cached(tmp_path):
    for kind in TEXTURE_KINDS:
        a, b = make_texture(kind=kind, variant=1), make_texture(kind=kind, variant=1)
        assert a.dtype == np.uint8 and a.shape == (128, 128, 3) and np.array_equal(a, b)
        assert a.std() > 2.0  # not a flat colour
        assert not np.array_equal(a, make_texture(kind=kind, variant=2))
    path = texture_path(kind="wood", variant=0, cache_dir=tmp_path)
    mtime = path.stat().st_mtime_ns
    assert texture_path(kind="wood", variant=0, cache_dir=tmp_path).stat().st_mtime_ns == mtime
