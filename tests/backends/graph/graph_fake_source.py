"""A tiny analytic source backend for graph-backend tests (not a plugin; tests import it).

Two rooms joined by a door, plus a separate island a lattice node can land on (so a build always
drops one component). Renders encode the pose: red = x * 50, green = y * 50, blue = 20 * heading
index; depth = 0.5 + 0.1 * heading index; some headings show an object (instance ids 7, 8, 9)
chosen to pass / fail the AVD object rule.
"""

from __future__ import annotations

import math

import numpy as np

from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import CameraSpec, MotionSpec, Observation, OdometryDelta, Pose, SceneObject

CELL = 0.05


def heading_index(heading: float) -> int:
    return int(round(heading / (math.pi / 6))) % 12


class TwoRoomSource(SceneBackend):
    id = "fake-two-rooms"

    def __init__(self, *, camera: CameraSpec, motion: MotionSpec) -> None:
        self.camera, self.motion = camera, motion
        self.render_calls = 0
        self.loaded = None

    def scenes(self, *, split: str) -> list[str]:
        return [f"tworooms/{split}-000"]

    def load(self, *, scene_id: str) -> None:
        self.loaded = scene_id

    def navigability(self) -> NavGrid:
        ys, xs = np.mgrid[0:40, 0:84]
        x, y = (xs + 0.5) * CELL, (ys + 0.5) * CELL
        room = (x > 0.1) & (x < 2.9) & (y > 0.1) & (y < 1.7)
        wall = (x > 1.4) & (x < 1.6) & ~((y > 0.6) & (y < 1.2))
        island = (x > 3.6) & (x < 4.0) & (y > 0.3) & (y < 0.7)
        return NavGrid(traversable=(room & ~wall) | island, origin=(0.0, 0.0), cell_size=CELL)

    def render(self, *, pose: Pose) -> Observation:
        self.render_calls += 1
        h, w = self.camera.height, self.camera.width
        k = heading_index(pose.heading)
        rgb = np.zeros((h, w, 3), np.uint8)
        rgb[..., 0] = int(pose.x * 50) % 256
        rgb[..., 1] = int(pose.y * 50) % 256
        rgb[..., 2] = 20 * k
        depth = np.full((h, w), 0.5 + 0.1 * k, np.float32)
        sem = np.zeros((h, w), np.int32)
        if k == 0:  # big and near: visited
            sem[4:16, 8:20] = 7
            depth[4:16, 8:20] = 1.0
        elif k == 6:  # near but tiny: 2x2 px at 32x24 is 36.75 px^2 at 84x84, not visited
            sem[10:12, 10:12] = 8
            depth[10:12, 10:12] = 1.0
        elif k == 3:  # big but far: not visited
            sem[2:20, 2:30] = 9
            depth[2:20, 2:30] = 2.5
        return Observation(rgb=rgb, depth=depth, semantic=sem, delta=OdometryDelta(), collided=False)

    def reset(self, *, pose: Pose | None = None, seed: int | None = None) -> Observation:
        return self.render(pose=pose or Pose(0.5, 0.5, 0.0))

    def step(self, *, action: int) -> Observation:
        raise NotImplementedError("the graph backend only renders its source")

    def objects(self) -> list[SceneObject]:
        return [
            SceneObject(instance_id=i, category="thing", center=(1.0, 1.0, 0.5), size=(0.2, 0.2, 0.2))
            for i in (7, 8, 9)
        ]

    def true_pose(self) -> Pose:
        return Pose(0.0, 0.0, 0.0)
