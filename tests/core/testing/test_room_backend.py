"""The one synthetic backend (core.testing.room_backend): both layouts against closed-form
geometry, the synthetic layout's floor equal to make_room(), scenes and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.errors import ConfigError, InvalidAction, SceneLoadError
from core.testing.room_backend import SCENE_ID, BoxRoomBackend, raster_floor
from core.testing.synthetic import make_context, make_room
from core.types import Action, CameraSpec, Pose


def test_the_synthetic_layout_is_the_room_of_make_room_and_make_context(room_backend):
    backend = room_backend()
    assert backend.scenes(split="train") == backend.scenes(split="test") == [SCENE_ID]
    backend.load(scene_id=SCENE_ID)
    room, grid = make_room(), backend.navigability()
    assert grid.cell_size == room.cell_size
    # The backend's floor is make_room()'s free floor eroded by the agent radius (0.18 m = 4 cells).
    x, y = grid.cell_to_world(*map(int, np.argwhere(grid.traversable)[0]))
    assert room.is_traversable(x, y)
    assert 0.6 * room.traversable.sum() < grid.traversable.sum() < room.traversable.sum()
    assert backend.objects() == list(make_context().objects)  # annotated, not rendered


def test_depth_is_exact_in_both_layouts(room_backend):
    camera = CameraSpec(width=33, height=33)
    # Synthetic: from (1.5, 2.5) looking along +x the centre ray meets the pillar's face at x = 3.5.
    synthetic = room_backend(camera=camera)
    obs = synthetic.reset(pose=Pose(1.5, 2.5, 0.0))
    assert obs.depth[16, 16] == pytest.approx(2.0, abs=1e-5)
    assert obs.depth.dtype == np.float32 and obs.rgb.dtype == np.uint8
    # Looking along -x the wall is at x = 0.1.
    assert synthetic.render(pose=Pose(1.5, 2.5, math.pi)).depth[16, 16] == pytest.approx(1.4, abs=1e-5)
    # Box layout: a 2 m half-width room, a 2 m tall box 1 m ahead (above the camera), instance id 7.
    box = room_backend("box", camera=camera, half_x=2.0, half_y=2.0, boxes=((7, (1.0, 0.0, 1.0), (0.2, 0.4, 2.0)),))
    obs = box.reset(pose=Pose(0.0, 0.0, 0.0))
    assert obs.depth[16, 16] == pytest.approx(0.9, abs=1e-5) and obs.semantic[16, 16] == 7
    assert box.render(pose=Pose(0.0, 0.0, math.pi)).depth[16, 16] == pytest.approx(2.0, abs=1e-5)
    assert [o.instance_id for o in box.objects()] == [7]


def test_collisions_keep_the_agent_radius_from_walls_and_boxes(room_backend):
    backend = room_backend("box", half_x=1.0, half_y=1.0)
    backend.reset(pose=Pose(1.0 - backend.motion.agent_radius - 0.1, 0.0, 0.0))
    obs = backend.step(action=int(Action.MOVE_FORWARD))
    assert obs.collided and obs.delta.forward == 0.0
    grid = raster_floor(floor=backend.floor, boxes=[], radius=backend.motion.agent_radius)
    assert grid.traversable.sum() == backend.navigability().traversable.sum()


def test_bad_input(room_backend):
    with pytest.raises(SceneLoadError, match="unknown scene 'box/test-000'; scenes of this room: synthetic/room-000"):
        room_backend().load(scene_id="box/test-000")
    with pytest.raises(ConfigError, match="layout should be 'synthetic' or 'box', got 'round'"):
        room_backend("round")
    with pytest.raises(InvalidAction):
        room_backend().step(action=True)
    box = BoxRoomBackend(camera=CameraSpec(width=8, height=8), motion=room_backend().motion)
    assert box.id == "box-room" and box.scenes(split="val") == ["box/val-000"]
