"""An analytic SceneBackend for exact tests: a rectangular room with optional box obstacles.

Depth is computed by ray-casting every pixel against axis-aligned boxes (slab method, vectorised),
so tests of the occupancy map and the environment can compare against closed-form geometry.
Not registered as a plugin; tests import it directly.
"""

from __future__ import annotations

import math

import numpy as np

from core.errors import SceneLoadError
from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import Action, CameraSpec, MotionSpec, Observation, OdometryDelta, Pose, SceneObject


def _slab(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ray parameters of rays origin + t * dirs against the box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t1 = (lo - origin) * inv
        t2 = (hi - origin) * inv
    t1 = np.nan_to_num(t1, nan=-np.inf)
    t2 = np.nan_to_num(t2, nan=np.inf)
    return np.minimum(t1, t2).max(axis=1), np.maximum(t1, t2).min(axis=1)


class BoxRoomBackend(SceneBackend):
    """Room ``[-hx, hx] x [-hy, hy] x [0, ceiling]`` with boxes ``(instance_id, center, size)``."""

    id = "fake-box-room"

    def __init__(
        self,
        *,
        camera: CameraSpec,
        motion: MotionSpec,
        half_x: float = 2.0,
        half_y: float = 2.0,
        ceiling: float = 2.6,
        boxes: tuple = (),
    ) -> None:
        self.camera, self.motion = camera, motion
        self.half = (half_x, half_y)
        self.ceiling = ceiling
        self.boxes = [(int(i), np.asarray(c, float), np.asarray(s, float)) for i, c, s in boxes]
        self._pose = Pose(0.0, 0.0, 0.0)
        self._loaded: str | None = None
        fx, fy, cx, cy = camera.intrinsics()
        v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
        self._left = (-(u - cx) / fx).ravel()
        self._up = (-(v - cy) / fy).ravel()
        self.render_calls = 0

    def scenes(self, *, split: str) -> list[str]:
        return [f"box/{split}-000"]

    def load(self, *, scene_id: str) -> None:
        if not scene_id.startswith("box/"):
            raise SceneLoadError(f"fake box room: unknown scene {scene_id!r}")
        self._loaded = scene_id

    def _blocked(self, x: float, y: float) -> bool:
        r = self.motion.agent_radius
        if abs(x) > self.half[0] - r or abs(y) > self.half[1] - r:
            return True
        for _, c, s in self.boxes:
            if abs(x - c[0]) < s[0] / 2 + r and abs(y - c[1]) < s[1] / 2 + r:
                return True
        return False

    def _observe(self, pose: Pose, delta: OdometryDelta, collided: bool) -> Observation:
        cam = self.camera
        ch, sh = math.cos(pose.heading), math.sin(pose.heading)
        dirs = np.stack([ch - sh * self._left, sh + ch * self._left, self._up], axis=1)  # per unit z-depth
        origin = np.array([pose.x, pose.y, cam.height_m])
        lo = np.array([-self.half[0], -self.half[1], 0.0])
        hi = np.array([self.half[0], self.half[1], self.ceiling])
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
        depth = np.where(depth <= cam.max_depth, depth, 0.0).astype(np.float32)
        palette = np.array([[200, 60, 60], [60, 200, 60], [60, 60, 200], [220, 220, 40]], np.uint8)
        rgb = palette[surface].reshape(cam.height, cam.width, 3)
        return Observation(
            rgb=rgb,
            depth=depth.reshape(cam.height, cam.width),
            semantic=sem.reshape(cam.height, cam.width),
            delta=delta,
            collided=collided,
        )

    def reset(self, *, pose: Pose | None = None, seed: int | None = None) -> Observation:
        if pose is None:
            rng = np.random.default_rng(seed)
            while True:
                x = rng.uniform(-self.half[0], self.half[0])
                y = rng.uniform(-self.half[1], self.half[1])
                if not self._blocked(x, y):
                    break
            pose = Pose(x, y, float(rng.uniform(-math.pi, math.pi)))
        self._pose = pose
        return self._observe(pose, OdometryDelta(), False)

    def step(self, *, action: int) -> Observation:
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

    def navigability(self) -> NavGrid:
        s = 0.05
        nx, ny = int(round(2 * self.half[0] / s)), int(round(2 * self.half[1] / s))
        ys, xs = np.mgrid[0:ny, 0:nx]
        cx = -self.half[0] + (xs + 0.5) * s
        cy = -self.half[1] + (ys + 0.5) * s
        r = self.motion.agent_radius
        ok = (np.abs(cx) <= self.half[0] - r) & (np.abs(cy) <= self.half[1] - r)
        for _, c, sz in self.boxes:
            ok &= ~((np.abs(cx - c[0]) < sz[0] / 2 + r) & (np.abs(cy - c[1]) < sz[1] / 2 + r))
        return NavGrid(traversable=ok, origin=(-self.half[0], -self.half[1]), cell_size=s)

    def objects(self) -> list[SceneObject]:
        return [SceneObject(instance_id=i, category="box", center=tuple(c), size=tuple(s)) for i, c, s in self.boxes]

    def true_pose(self) -> Pose:
        return self._pose


class TintedBoxRoomBackend(BoxRoomBackend):
    """The box room where every view taken from inside a tinted rectangle ``(x0, x1, y0, y1,
    rgb)`` shows that colour (shaded by depth, so views differ a little): a place that looks
    unique, or, with one colour in two rectangles, a look that repeats across the room."""

    def __init__(self, *, tints: tuple = (), **kw) -> None:
        super().__init__(**kw)
        self.tints = tints

    def _observe(self, pose: Pose, delta: OdometryDelta, collided: bool) -> Observation:
        obs = super()._observe(pose, delta, collided)
        for x0, x1, y0, y1, rgb in self.tints:
            if x0 <= pose.x <= x1 and y0 <= pose.y <= y1:
                shade = np.clip(1.2 - obs.depth / 10.0, 0.5, 1.0)[..., None]
                tinted = (np.asarray(rgb, np.float32) * shade).astype(np.uint8)
                return Observation(rgb=tinted, depth=obs.depth, semantic=None, delta=delta, collided=collided)
        return Observation(rgb=obs.rgb, depth=obs.depth, semantic=None, delta=delta, collided=collided)
