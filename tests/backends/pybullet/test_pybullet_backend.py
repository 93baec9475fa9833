"""The pybullet backend: box-room ground truth, motion, seeding, bad inputs and the EGL option."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

import backends.pybullet.camera as camera_mod
from backends.pybullet.backend import PyBulletBackend
from backends.pybullet.navigability import largest_region
from core.errors import BackendCheckError, ConfigError, InvalidAction, SceneLoadError, UnknownComponent
from core.testing.backend_checker import check_backend
from core.types import Action, CameraSpec, MotionSpec, Pose


@pytest.fixture(scope="module")
def house():
    backend = PyBulletBackend(camera=CameraSpec(width=32, height=32), motion=MotionSpec.mp3d_like())
    backend.load(scene_id="procedural-small/val-002")
    yield backend
    backend.close()


def test_box_room_navigable_area_and_walls():
    motion = MotionSpec(agent_radius=0.2)
    backend = PyBulletBackend(camera=CameraSpec(), motion=motion)
    backend.load(scene_id="procedural-box/5x4")
    grid = backend.navigability()
    # free floor is [0, 5] x [0, 4]; the centre may come within the radius of the walls
    expected = (5.0 - 2 * 0.2) * (4.0 - 2 * 0.2)
    area = grid.reachable_area(2.5, 2.0)
    assert abs(area - expected) / expected < 0.05, (area, expected)
    assert grid.is_traversable(0.3, 0.3) and not grid.is_traversable(0.1, 2.0) and not grid.is_traversable(5.05, 2.0)
    assert backend.objects() == []
    # straight-line geodesic across the room
    assert grid.geodesic_distance((1.0, 2.0), (4.0, 2.0)) == pytest.approx(3.0, abs=0.1)
    # walking into the east wall stops 'radius' short of it
    backend.reset(pose=Pose(2.5, 2.0, 0.0))
    collided = False
    for _ in range(20):
        delta, collided = backend.move(action=Action.MOVE_FORWARD)
        if collided:
            break
    assert collided and delta.forward == 0.0
    x = backend.true_pose().x
    assert 5.0 - 0.2 - 0.3 < x <= 5.0 - 0.2
    obs = backend.render(pose=Pose(2.5, 2.0, 0.0))
    fx, _, cx, _ = backend.camera_spec.intrinsics()
    assert obs.depth[42, 42] == pytest.approx(2.5, abs=0.02)  # the east wall face at x = 5
    assert (obs.semantic == 0).all()
    backend.close()


def test_random_steps_never_leave_the_navigable_region(house):
    grid = house.navigability()
    region = largest_region(grid.traversable)
    rng = np.random.default_rng(7)
    house.reset(seed=11)
    actions = rng.choice(3, size=10_000, p=[0.6, 0.2, 0.2])
    prev = house.true_pose()
    collisions = 0
    for a in actions.tolist():
        delta, collided = house.move(action=a)
        pose = house.true_pose()
        r, c = grid.world_to_cell(pose.x, pose.y)
        assert region[r, c], (pose, a)
        # the reported delta is the true motion
        moved = prev.compose(delta)
        assert math.hypot(moved.x - pose.x, moved.y - pose.y) < 1e-9
        assert abs(math.remainder(moved.heading - pose.heading, 2 * math.pi)) < 1e-9
        collisions += collided
        prev = pose
    assert 0 < collisions < 6000


def test_last_free_mode_slides_up_to_the_wall():
    backend = PyBulletBackend(
        camera=CameraSpec(width=16, height=16), motion=MotionSpec(forward_m=0.25), on_collision="last-free"
    )
    backend.load(scene_id="procedural-box/3x3")
    backend.reset(pose=Pose(1.5, 1.5, 0.0))
    xs = []
    for _ in range(10):
        delta, collided = backend.move(action=0)
        xs.append(backend.true_pose().x)
    assert collided and xs[-1] > 3.0 - 0.18 - 0.06  # slid to within a sub-step of the limit
    assert all(b >= a for a, b in zip(xs, xs[1:]))
    backend.close()


def test_same_seed_same_scene_and_trajectory():
    def run():
        backend = PyBulletBackend(camera=CameraSpec(width=24, height=24), motion=MotionSpec.avd_like())
        backend.load(scene_id="procedural-large/test-004")
        obs = [backend.reset(seed=5)]
        poses = [backend.true_pose()]
        rng = np.random.default_rng(1)
        for a in rng.integers(0, 3, 40).tolist():
            obs.append(backend.step(action=a))
            poses.append(backend.true_pose())
        objs = backend.objects()
        trav = backend.navigability().traversable.copy()
        backend.close()
        return obs, poses, objs, trav

    o1, p1, ob1, t1 = run()
    o2, p2, ob2, t2 = run()
    assert p1 == p2 and ob1 == ob2 and np.array_equal(t1, t2)
    assert all(np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth) for a, b in zip(o1, o2))
    assert len({(p.x, p.y) for p in p1}) > 3  # it moved


def test_reset_seed_and_render_pose(house):
    a = house.reset(seed=3)
    pa = house.true_pose()
    house.step(action=0)
    b = house.reset(seed=3)
    assert house.true_pose() == pa and np.array_equal(a.rgb, b.rgb)
    assert house.navigability().is_traversable(pa.x, pa.y)
    before = house.true_pose()
    view = house.render(pose=Pose(pa.x, pa.y, pa.heading + 1.0))
    assert house.true_pose() == before and view.delta.forward == 0 and not view.collided
    assert not np.array_equal(view.rgb, b.rgb)


def test_objects_have_categories_sizes_and_ids(house):
    objs = house.objects()
    assert len(objs) >= 5
    assert sorted(o.instance_id for o in objs) == list(range(1, len(objs) + 1))
    for o in objs:
        assert o.category and all(0.0 < s < 3.0 for s in o.size) and o.center[2] > 0


def test_conformance_checker_passes():
    cam, motion = CameraSpec(width=32, height=24), MotionSpec.avd_like()
    backend = PyBulletBackend(camera=cam, motion=motion, scene_set="procedural-large")
    check_backend(backend, camera=cam, motion=motion)
    backend.close()


@pytest.mark.parametrize("action", [3, -1, float("nan"), 1.5, "forward", None, True])
def test_invalid_actions(house, action):
    house.reset(seed=0)
    with pytest.raises(InvalidAction, match="action must be an int"):
        house.step(action=action)


def test_numpy_and_enum_actions_accepted(house):
    house.reset(seed=0)
    for a in (np.int64(1), Action.TURN_RIGHT, np.array(0), 2.0):
        house.step(action=a)


def test_start_pose_inside_a_wall(house):
    wall = house.layout.walls[0]
    with pytest.raises(SceneLoadError, match="not navigable"):
        house.reset(pose=Pose(wall.center[0], wall.center[1], 0.0))
    with pytest.raises(SceneLoadError, match="finite"):
        house.reset(pose=Pose(float("nan"), 1.0, 0.0))


def test_calls_before_load():
    backend = PyBulletBackend(camera=CameraSpec(width=8, height=8), motion=MotionSpec())
    with pytest.raises(SceneLoadError, match="before load"):
        backend.reset(seed=0)
    with pytest.raises(SceneLoadError, match="before load"):
        backend.navigability()
    backend.load(scene_id="procedural-box/2x2")
    with pytest.raises(SceneLoadError, match="before reset"):
        backend.step(action=0)
    backend.close()


@pytest.mark.parametrize(
    "scene_id, hint",
    [
        ("procedural-smal/test-003", "procedural-small"),
        ("procedural-small/test-030", "test-000 .. test-009"),
        ("procedural-large/tset-001", "procedural-large/test-001"),
        ("procedural-box/0.5x3", "W, D >= 1"),
    ],
)
def test_unknown_scene_ids(house, scene_id, hint):
    with pytest.raises(UnknownComponent, match="did you mean|>= 1") as err:
        house.load(scene_id=scene_id)
    assert hint in str(err.value)


@pytest.mark.parametrize(
    "options, key",
    [
        ({"renderer": "vulkan"}, "renderer"),
        ({"on_collision": "bounce"}, "on_collision"),
        ({"agent_height": 0.1}, "agent_height"),
        ({"mesh_up_axis": "x"}, "mesh_up_axis"),
    ],
)
def test_bad_options(options, key):
    with pytest.raises(ConfigError, match=key):
        PyBulletBackend(camera=CameraSpec(), motion=MotionSpec(), **options)
    with pytest.raises(UnknownComponent, match="procedural-small"):
        PyBulletBackend(camera=CameraSpec(), motion=MotionSpec(), scene_set="procedural-smal")


def test_egl_unavailable_plugin_missing(monkeypatch):
    monkeypatch.setattr(camera_mod, "egl_plugin_path", lambda: None)
    with pytest.raises(BackendCheckError, match="no eglRenderer"):
        PyBulletBackend(camera=CameraSpec(), motion=MotionSpec(), renderer="egl")


def test_egl_unavailable_plugin_fails_to_load(monkeypatch):
    monkeypatch.setattr(camera_mod, "egl_plugin_path", lambda: "/nonexistent/eglRenderer.so")
    with pytest.raises(BackendCheckError, match="failed to"):
        PyBulletBackend(camera=CameraSpec(), motion=MotionSpec(), renderer="egl")


def test_clients_are_independent():
    a = PyBulletBackend(camera=CameraSpec(width=16, height=16), motion=MotionSpec())
    b = PyBulletBackend(camera=CameraSpec(width=16, height=16), motion=MotionSpec())
    assert a.client_id != b.client_id
    a.load(scene_id="procedural-box/3x3")
    b.load(scene_id="procedural-box/6x3")
    assert p.getNumBodies(physicsClientId=a.client_id) == p.getNumBodies(physicsClientId=b.client_id)
    assert a.navigability().shape != b.navigability().shape
    a.close()
    b.close()


def test_geometry_rays_block_what_the_grid_misses():
    """The swept ray check stops a move into geometry even where the grid (here: all free) allows it."""
    from backends.pybullet.motion import KinematicAgent
    from core.navgrid import NavGrid

    backend = PyBulletBackend(camera=CameraSpec(width=8, height=8), motion=MotionSpec())
    backend.load(scene_id="procedural-box/3x3")
    everywhere = NavGrid(traversable=np.ones((100, 100), bool), origin=(-1.0, -1.0), cell_size=0.05)
    agent = KinematicAgent(client_id=backend.client_id, motion=backend.motion, navgrid=everywhere, agent_height=1.5)
    pose = Pose(1.5, 1.5, 0.0)
    for _ in range(20):
        new, dist, collided = agent.forward(pose)
        if collided:
            break
        pose = new
    assert collided and 3.0 - 0.25 - 0.18 <= pose.x <= 3.0 - 0.18 + 1e-9
    # a flank ray catches a thin pole the centre ray passes by
    pole = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.02, 0.02, 1.0], physicsClientId=backend.client_id)
    p.createMultiBody(0, pole, basePosition=[1.2, 0.5 + 0.15, 1.0], physicsClientId=backend.client_id)
    _, _, collided = agent.forward(Pose(1.0, 0.5, 0.0))
    assert collided
    backend.close()


def test_untextured_option_keeps_geometry_and_changes_only_colours(house):
    flat = PyBulletBackend(camera=house.camera_spec, motion=house.motion, textures=False)
    flat.load(scene_id=house.scene_id)
    house.reset(seed=9)
    pose = house.true_pose()
    a, b = house.render(pose=pose), flat.render(pose=pose)
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.semantic, b.semantic)
    assert not np.array_equal(a.rgb, b.rgb)
    # flat colours are the textures' means: the images agree on average
    assert abs(float(a.rgb.mean()) - float(b.rgb.mean())) < 20
    with pytest.raises(SceneLoadError, match="finite"):
        flat.render(pose=Pose(float("inf"), 0.0, 0.0))
    flat.close()
