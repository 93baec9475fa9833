"""A tiny, dependency-free SceneBackend over the synthetic room of ``core.testing.synthetic``.

It ray-casts depth against the room's NavGrid, shades RGB by depth and wall direction, and moves
the agent by the MotionSpec with collisions against the grid. It exists so the backend checker
(and plugin authors' tests) have a real, fast backend to run against; it is not registered as a
plugin and is not a benchmark scene.
"""

from __future__ import annotations

import math

import numpy as np

from core.errors import InvalidAction, UnknownComponent
from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.testing.synthetic import make_context, make_room, render_depth
from core.types import Action, CameraSpec, MotionSpec, Observation, OdometryDelta, Pose, SceneObject

SCENE_ID = "synthetic/room-000"


class SyntheticRoomBackend(SceneBackend):
    """One 6 m x 5 m room (scene ``synthetic/room-000``, in every split)."""

    id = "synthetic-room"
    description = "a ray-cast test room for conformance checks"

    def __init__(self, *, camera: CameraSpec, motion: MotionSpec) -> None:
        self.camera = camera
        self.motion = motion
        self._grid: NavGrid | None = None
        self._pose = Pose(1.5, 2.5, 0.0)

    def scenes(self, *, split: str) -> list[str]:
        return [SCENE_ID]

    def load(self, *, scene_id: str) -> None:
        if scene_id != SCENE_ID:
            raise UnknownComponent(f"unknown scene '{scene_id}'. Scenes of synthetic-room: {SCENE_ID}")
        self._grid = make_room()

    def _observe(self, *, pose: Pose, delta: OdometryDelta, collided: bool) -> Observation:
        depth = render_depth(navgrid=self.navigability(), pose=pose, camera=self.camera)
        shade = np.clip(255.0 * (1.0 - depth / self.camera.max_depth), 0, 255).astype(np.uint8)
        rgb = np.stack([shade, shade // 2, 255 - shade], axis=-1)
        semantic = np.zeros(depth.shape, dtype=np.int32)
        return Observation(rgb=rgb, depth=depth, semantic=semantic, delta=delta, collided=collided)

    def reset(self, *, pose: Pose | None = None, seed: int | None = None) -> Observation:
        grid = self.navigability()
        if pose is None:
            rng = np.random.default_rng(seed)
            rows, cols = np.nonzero(grid.traversable)
            k = int(rng.integers(len(rows)))
            x, y = grid.cell_to_world(int(rows[k]), int(cols[k]))
            pose = Pose(x, y, float(rng.uniform(-math.pi, math.pi)))
        self._pose = pose
        return self._observe(pose=pose, delta=OdometryDelta(), collided=False)

    def step(self, *, action: int) -> Observation:
        if isinstance(action, bool) or not isinstance(action, (int, np.integer)) or not 0 <= action < len(Action):
            raise InvalidAction(f"synthetic-room: action should be 0, 1 or 2, got {action!r}")
        if action == Action.MOVE_FORWARD:
            delta = OdometryDelta(forward=self.motion.forward_m)
        else:
            sign = 1.0 if action == Action.TURN_LEFT else -1.0
            delta = OdometryDelta(turn=sign * math.radians(self.motion.turn_deg))
        nxt = self._pose.compose(delta)
        collided = not self.navigability().is_traversable(nxt.x, nxt.y)
        if collided:
            delta, nxt = OdometryDelta(), self._pose
        self._pose = nxt
        return self._observe(pose=nxt, delta=delta, collided=collided)

    def render(self, *, pose: Pose) -> Observation:
        return self._observe(pose=pose, delta=OdometryDelta(), collided=False)

    def navigability(self) -> NavGrid:
        if self._grid is None:
            raise UnknownComponent(f"synthetic-room: no scene loaded; call load(scene_id='{SCENE_ID}') first")
        return self._grid

    def objects(self) -> list[SceneObject]:
        return list(make_context().objects)

    def true_pose(self) -> Pose:
        return self._pose
