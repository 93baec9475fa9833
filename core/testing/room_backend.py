"""The one synthetic SceneBackend of ExploreBench's tests: a walled room with box obstacles.

Depth is ray-cast analytically: every pixel's ray against the room's axis-aligned walls, floor and
ceiling and its boxes (slab method, vectorised), so tests can compare an occupancy map or an
environment against closed-form geometry. The agent moves by the MotionSpec and collides (a disc
of ``motion.agent_radius``) with the walls and the boxes. Dependency-free and fast; it is not
registered as a plugin and is not a benchmark scene. Two layouts share the code:

- ``layout="synthetic"`` (the default): the synthetic room of ``core.testing.synthetic`` — the
  6 m x 5 m room with 0.1 m walls and a 0.6 m pillar of ``make_room()``, ceiling 2.5 m, scene
  ``synthetic/room-000`` in every split, the three annotated objects of ``make_context()``.
  The conformance checks (``explore check``) run against it.
- ``layout="box"``: a room ``[-half_x, half_x] x [-half_y, half_y] x [0, ceiling]`` centred on the
  origin with boxes ``(instance_id, center, size)`` (rendered with their ids in the semantic
  image, and listed by ``objects()``); scenes ``box/<split>-000``. ``BoxRoomBackend`` is this
  layout with its own plugin id, for tests that register it as a backend.

``tints`` ``((x0, x1, y0, y1, rgb), ...)``: every view taken from inside a rectangle shows that
colour (shaded by depth, so views differ a little) and no segmentation: a place that looks
unique, or, with one colour in two rectangles, a look that repeats across the room.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from core.errors import ConfigError, InvalidAction, SceneLoadError
from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import Action, CameraSpec, MotionSpec, Observation, OdometryDelta, Pose, SceneObject

SCENE_ID = "synthetic/room-000"
CELL = 0.05  # navigability raster, metres
# The synthetic layout: the free floor of make_room() (inside 0.1 m walls of a 6 m x 5 m room),
# its pillar (cells 40:52 x 70:82 of the 0.05 m grid) and the annotated objects of make_context().
SYNTHETIC_FLOOR = ((0.1, 0.1), (5.9, 4.9))
SYNTHETIC_EXTENT = ((0.0, 0.0), (6.0, 5.0))
SYNTHETIC_CEILING = 2.5
SYNTHETIC_PILLAR = (0, (3.8, 2.3, 1.25), (0.6, 0.6, 2.5))  # id 0: structure, not an object
SYNTHETIC_OBJECTS = (
    SceneObject(instance_id=1, category="chair", center=(1.0, 1.0, 0.45), size=(0.5, 0.5, 0.9)),
    SceneObject(instance_id=2, category="table", center=(4.5, 4.0, 0.4), size=(1.0, 0.6, 0.8)),
    SceneObject(instance_id=3, category="plant", center=(0.8, 4.2, 0.5), size=(0.3, 0.3, 1.0)),
)
_PALETTE = np.array([[200, 60, 60], [60, 200, 60], [60, 60, 200], [220, 220, 40]], np.uint8)


def _slab(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ray parameters of rays origin + t * dirs against the box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t1 = (lo - origin) * inv
        t2 = (hi - origin) * inv
    t1 = np.nan_to_num(t1, nan=-np.inf)
    t2 = np.nan_to_num(t2, nan=np.inf)
    return np.minimum(t1, t2).max(axis=1), np.maximum(t1, t2).min(axis=1)


def raster_floor(
    *, floor: tuple, boxes: Sequence[tuple], radius: float, extent: tuple | None = None, cell: float = CELL
) -> NavGrid:
    """A NavGrid over ``extent`` (default: the floor rectangle) whose cell centres are traversable
    when a disc of ``radius`` there stays on ``floor`` ((x0, y0), (x1, y1)) and off every box."""
    (x0, y0), (x1, y1) = extent or floor
    nx, ny = int(round((x1 - x0) / cell)), int(round((y1 - y0) / cell))
    ys, xs = np.mgrid[0:ny, 0:nx]
    cx, cy = x0 + (xs + 0.5) * cell, y0 + (ys + 0.5) * cell
    (fx0, fy0), (fx1, fy1) = floor
    ok = (cx >= fx0 + radius) & (cx <= fx1 - radius) & (cy >= fy0 + radius) & (cy <= fy1 - radius)
    for _, c, s in boxes:
        ok &= ~((np.abs(cx - c[0]) < s[0] / 2 + radius) & (np.abs(cy - c[1]) < s[1] / 2 + radius))
    return NavGrid(traversable=ok, origin=(x0, y0), cell_size=cell)


class SyntheticRoomBackend(SceneBackend):
    """A ray-cast room with boxes; ``layout`` "synthetic" (default) or "box" (see the module)."""

    id = "synthetic-room"
    description = "a ray-cast test room with box obstacles (core.testing.room_backend)"
    layout = "synthetic"

    def __init__(
        self,
        *,
        camera: CameraSpec,
        motion: MotionSpec,
        layout: str | None = None,
        half_x: float = 2.0,
        half_y: float = 2.0,
        ceiling: float = 2.6,
        boxes: Sequence[Any] = (),
        tints: Sequence[Any] = (),
    ) -> None:
        self.camera, self.motion = camera, motion
        self.layout = layout or type(self).layout
        boxes = [(int(i), np.asarray(c, float), np.asarray(s, float)) for i, c, s in boxes]
        if self.layout == "synthetic":
            self.floor, self.ceiling = SYNTHETIC_FLOOR, SYNTHETIC_CEILING
            i, c, s = SYNTHETIC_PILLAR
            self.boxes = [(i, np.asarray(c, float), np.asarray(s, float)), *boxes]
            self._annotated: tuple[SceneObject, ...] | None = SYNTHETIC_OBJECTS
        elif self.layout == "box":
            self.floor, self.ceiling = ((-half_x, -half_y), (half_x, half_y)), ceiling
            self.boxes, self._annotated = boxes, None
        else:
            raise ConfigError(f"{self.id}: layout should be 'synthetic' or 'box', got {self.layout!r}")
        self.tints = tuple(tints)
        self._pose = Pose(1.5, 2.5, 0.0) if self.layout == "synthetic" else Pose(0.0, 0.0, 0.0)
        self._loaded: str | None = None
        self._grid: NavGrid | None = None
        fx, fy, cx, cy = camera.intrinsics()
        v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
        self._left = (-(u - cx) / fx).ravel()
        self._up = (-(v - cy) / fy).ravel()
        self.render_calls = 0

    # ------------------------------------------------------------------ scenes

    def scenes(self, *, split: str) -> list[str]:
        return [SCENE_ID] if self.layout == "synthetic" else [f"box/{split}-000"]

    def load(self, *, scene_id: str) -> None:
        ok = scene_id == SCENE_ID if self.layout == "synthetic" else scene_id.startswith("box/")
        if not ok:
            known = SCENE_ID if self.layout == "synthetic" else "box/<split>-000"
            raise SceneLoadError(f"{self.id}: unknown scene {scene_id!r}; scenes of this room: {known}")
        self._loaded = scene_id

    def navigability(self) -> NavGrid:
        if self._grid is None:
            self._grid = raster_floor(floor=self.floor, boxes=self.boxes, radius=self.motion.agent_radius)
        return self._grid

    def objects(self) -> list[SceneObject]:
        if self._annotated is not None:
            return list(self._annotated)
        return [
            SceneObject(instance_id=i, category="box", center=tuple(c), size=tuple(s)) for i, c, s in self.boxes if i
        ]

    def true_pose(self) -> Pose:
        return self._pose

    # ------------------------------------------------------------------ motion

    def _blocked(self, x: float, y: float) -> bool:
        r = self.motion.agent_radius
        (x0, y0), (x1, y1) = self.floor
        if not (x0 + r <= x <= x1 - r and y0 + r <= y <= y1 - r):
            return True
        return any(abs(x - c[0]) < s[0] / 2 + r and abs(y - c[1]) < s[1] / 2 + r for _, c, s in self.boxes)

    def reset(self, *, pose: Pose | None = None, seed: int | None = None) -> Observation:
        if pose is None:
            rng = np.random.default_rng(seed)
            (x0, y0), (x1, y1) = self.floor
            while True:
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                if not self._blocked(x, y):
                    break
            pose = Pose(x, y, float(rng.uniform(-math.pi, math.pi)))
        self._pose = pose
        return self._observe(pose, OdometryDelta(), False)

    def step(self, *, action: int) -> Observation:
        if isinstance(action, bool) or not isinstance(action, (int, np.integer)) or not 0 <= action < len(Action):
            raise InvalidAction(f"{self.id}: action should be 0, 1 or 2, got {action!r}")
        p = self._pose
        if action == Action.MOVE_FORWARD:
            new = p.compose(OdometryDelta(forward=self.motion.forward_m))
            if self._blocked(new.x, new.y):
                return self._observe(p, OdometryDelta(), True)
        else:
            turn = math.radians(self.motion.turn_deg) * (1 if action == Action.TURN_LEFT else -1)
            new = p.compose(OdometryDelta(turn=turn))
        delta = p.delta_to(new)
        self._pose = new
        return self._observe(new, delta, False)

    def render(self, *, pose: Pose) -> Observation:
        self.render_calls += 1
        return self._observe(pose, OdometryDelta(), False)

    # ------------------------------------------------------------------ rendering

    def _observe(self, pose: Pose, delta: OdometryDelta, collided: bool) -> Observation:
        cam = self.camera
        ch, sh = math.cos(pose.heading), math.sin(pose.heading)
        dirs = np.stack([ch - sh * self._left, sh + ch * self._left, self._up], axis=1)  # per unit z-depth
        origin = np.array([pose.x, pose.y, cam.height_m])
        (x0, y0), (x1, y1) = self.floor
        lo, hi = np.array([x0, y0, 0.0]), np.array([x1, y1, self.ceiling])
        _, t_room = _slab(origin, dirs, lo, hi)  # inside the room: the exit is the wall/floor hit
        depth = t_room.copy()
        sem = np.zeros(depth.shape, np.int32)
        surface = np.argmin(np.abs(origin + t_room[:, None] * dirs - np.where(dirs > 0, hi, lo)), axis=1)
        for iid, c, s in self.boxes:
            t_in, t_out = _slab(origin, dirs, c - s / 2, c + s / 2)
            hit = (t_in <= t_out) & (t_in > 0) & (t_in < depth)
            depth[hit] = t_in[hit]
            sem[hit] = iid
            surface[hit] = 3
        depth = np.where((depth <= cam.max_depth) & (depth >= cam.min_depth), depth, 0.0).astype(np.float32)
        depth = depth.reshape(cam.height, cam.width)
        for tx0, tx1, ty0, ty1, rgb in self.tints:
            if tx0 <= pose.x <= tx1 and ty0 <= pose.y <= ty1:
                shade = np.clip(1.2 - depth / 10.0, 0.5, 1.0)[..., None]
                tinted = (np.asarray(rgb, np.float32) * shade).astype(np.uint8)
                return Observation(rgb=tinted, depth=depth, semantic=None, delta=delta, collided=collided)
        rgb = _PALETTE[surface].reshape(cam.height, cam.width, 3)
        if self.layout == "synthetic":  # shaded by depth too, so views of one wall differ
            shade = np.clip(1.2 - depth / cam.max_depth, 0.4, 1.0)[..., None]
            rgb = (rgb * shade).astype(np.uint8)
        return Observation(
            rgb=rgb,
            depth=depth,
            semantic=None if self.tints else sem.reshape(cam.height, cam.width),
            delta=delta,
            collided=collided,
        )


class BoxRoomBackend(SyntheticRoomBackend):
    """``SyntheticRoomBackend`` in the "box" layout, under its own id (for tests that register
    the room as a backend plugin and give ``half_x`` / ``half_y`` / ``boxes`` as options)."""

    id = "box-room"
    description = "a ray-cast box room centred on the origin (core.testing.room_backend)"
    layout = "box"
