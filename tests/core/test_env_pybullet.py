"""The occupancy map and the env on the real PyBullet backend's box room (procedural-box/4x4)."""

from __future__ import annotations

import math

import pytest
from gymnasium.utils.env_checker import check_env
from test_occupancy import _true_seen_cells

from backends.pybullet.backend import PyBulletBackend
from core.env import ExplorationEnv
from core.occupancy import MapProfile, OccupancyMap
from core.types import Action, CameraSpec, MotionSpec, Pose

CAM = CameraSpec()
EYE = (2.05, 1.95)  # near the centre of the 4 x 4 m room [0, 4]^2, off the cell boundaries


@pytest.fixture(scope="module")
def box_backend():
    backend = PyBulletBackend(camera=CAM, motion=MotionSpec.mp3d_like(), scene_set="procedural-small")
    backend.load(scene_id="procedural-box/4x4")
    yield backend
    backend.close()


@pytest.mark.parametrize("profile", [MapProfile.avd_like(), MapProfile.mp3d_like()], ids=lambda p: p.name)
def test_full_turn_in_pybullet_box_room(box_backend, profile):
    omap = OccupancyMap(profile=profile, center=(2.0 + profile.cell_size / 2, 2.0 + profile.cell_size / 2))
    headings = [0.2 + k * 2 * math.pi / 36 for k in range(36)]
    for h in headings:
        pose = Pose(EYE[0], EYE[1], h)
        omap.update(depth=box_backend.render(pose=pose).depth, pose=pose, camera=CAM)
    truth = _true_seen_cells(omap, lo=(0.0, 0.0), hi=(4.0, 4.0), eye=EYE, headings=headings, cam=CAM)
    truth *= profile.cell_size**2
    assert abs(omap.seen_area - truth) / truth < 0.05, (omap.seen_area, truth)


def test_env_on_pybullet_box_room_by_registry_id():
    env = ExplorationEnv(backend="pybullet", scenes=["procedural-box/4x4"], max_steps=36)
    obs, info = env.reset(seed=0, options={"start_pose": Pose(EYE[0], EYE[1], 0.2)})
    headings = [info["true_pose"].heading]
    for _ in range(35):
        obs, _, _, _, info = env.step(Action.TURN_LEFT)
        headings.append(info["true_pose"].heading)
    truth = _true_seen_cells(info["map"], lo=(0.0, 0.0), hi=(4.0, 4.0), eye=EYE, headings=headings, cam=CAM) * 0.01
    # The env centres its map on the start pose, so cell edges may meet the walls: allow for that.
    assert abs(info["seen_area"] - truth) / truth < 0.05, (info["seen_area"], truth)
    assert not info["collided"] and info["step"] == 35
    env.close()


def test_check_env_on_a_procedural_house():
    env = ExplorationEnv(
        backend="pybullet",
        backend_options={"scene_set": "procedural-small"},
        scenes=["procedural-small/test-003"],
        max_steps=10,
    )
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=2)
    assert env.context.objects and env.context.episode.scene_id == "procedural-small/test-003"
    env.close()


def test_pybullet_start_pose_in_a_wall():
    env = ExplorationEnv(backend="pybullet", scenes=["procedural-box/4x4"])
    from core.errors import ConfigError

    with pytest.raises(ConfigError, match="not navigable"):
        env.reset(seed=0, options={"start_pose": Pose(0.05, 2.0, 0.0)})  # within the agent radius of a wall
    env.close()


def test_gymnasium_ids_make_working_envs():
    import gymnasium

    env = gymnasium.make("backends.pybullet.plugin:explore/PyBullet-avd-like-v0")
    obs, info = env.reset(seed=0)
    assert info["true_pose"] and obs["fine_map"].shape == (84, 84, 2)
    base = env.unwrapped
    assert base.profile == "avd-like" and len(base.scenes) == 40
    assert all(s.startswith("procedural-small/train-") for s in base.scenes)
    obs, r, term, trunc, info = env.step(0)
    assert not term
    env.close()
