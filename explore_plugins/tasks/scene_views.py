"""Views of a loaded scene for the task models: snapping poses to what a backend can render, and
uniformly sampled views (the training data of both task models and the query views of the tasks).

A continuous backend renders any pose; a discrete viewpoint-graph backend renders its nearest view
(``SceneBackend.render`` snaps), so labels must be computed from the *snapped* pose. The graph
backend exposes its graph as ``view_graph`` (documented in backends/graph/backend.py); that is the
one backend-specific capability used here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import Observation, Pose


def pose_snapper(backend: SceneBackend) -> Callable[[Pose], Pose]:
    """The pose ``backend.render(pose=p)`` actually shows for a requested pose ``p``."""
    graph = getattr(backend, "view_graph", None)  # graph backend only; a property, so read once
    if graph is None:
        return lambda pose: pose
    return lambda pose: graph.view_pose(*graph.nearest_view(x=pose.x, y=pose.y, heading=pose.heading))


@dataclass(frozen=True)
class ViewSet:
    """Rendered views: poses (N, 3) world x, y, heading; rgb (N, H, W, 3) uint8; centre depth (N,);
    depth (N, H, W) float32 metres."""

    poses: np.ndarray
    rgb: np.ndarray
    centre_depth: np.ndarray
    depth: np.ndarray

    def __len__(self) -> int:
        return len(self.poses)


Render = Callable[..., Observation]  # ``render(pose=...)``: a backend's or GroundTruth's


def render_views(render: Render, poses: list[Pose]) -> ViewSet:
    """Render ``poses`` (already snapped) with ``render(pose=)`` (``backend.render`` of the loaded
    scene, or a task's ``GroundTruth.render``)."""
    rgb, depth = [], []
    for pose in poses:
        obs = render(pose=pose)
        rgb.append(np.asarray(obs.rgb, np.uint8))
        depth.append(np.asarray(obs.depth, np.float32))
    rows = np.array([[p.x, p.y, p.heading] for p in poses], np.float64).reshape(-1, 3)
    if not rgb:
        return ViewSet(poses=rows, rgb=np.zeros((0, 1, 1, 3), np.uint8), centre_depth=np.zeros(0),
                       depth=np.zeros((0, 1, 1), np.float32))  # fmt: skip
    full = np.stack(depth)
    centre = full[:, full.shape[1] // 2, full.shape[2] // 2].astype(np.float64)
    return ViewSet(poses=rows, rgb=np.stack(rgb), centre_depth=centre, depth=full)


def sample_views(*, backend: SceneBackend, navgrid: NavGrid, count: int, rng: np.random.Generator) -> ViewSet:
    """``count`` views at uniformly random traversable cells and headings (snapped, de-duplicated
    by pose, so a small graph scene may give fewer)."""
    snap = pose_snapper(backend)
    cells = np.argwhere(navgrid.traversable)
    if len(cells) == 0:
        return render_views(backend.render, [])
    picks = cells[rng.integers(len(cells), size=count)]
    headings = rng.uniform(-math.pi, math.pi, size=count)
    poses, seen = [], set()
    for (r, c), h in zip(picks, headings):
        x, y = navgrid.cell_to_world(int(r), int(c))
        pose = snap(Pose(float(x), float(y), float(h)))
        key = (round(pose.x, 3), round(pose.y, 3), round(pose.heading, 3))
        if key not in seen:
            seen.add(key)
            poses.append(pose)
    return render_views(backend.render, poses)


def grid_query_poses(
    *, navgrid: NavGrid, spacing_m: float, headings: int, snap: Callable[[Pose], Pose] = lambda p: p
) -> list[Pose]:
    """The reconstruction query poses: traversable points of a ``spacing_m`` grid over the scene,
    ``headings`` uniformly spaced headings at each (paper appendix: 1 m x 4 avd-like, 2 m x 3
    mp3d-like), snapped to renderable poses (``snap``, see :func:`pose_snapper`) and
    de-duplicated; deterministic for a scene."""
    h, w = navgrid.traversable.shape
    x0, y0 = navgrid.cell_to_world(0, 0)
    x1, y1 = navgrid.cell_to_world(h - 1, w - 1)
    xs = np.arange(min(x0, x1) + spacing_m / 2, max(x0, x1), spacing_m)
    ys = np.arange(min(y0, y1) + spacing_m / 2, max(y0, y1), spacing_m)
    out, seen = [], set()
    for y in ys:
        for x in xs:
            if not navgrid.is_traversable(float(x), float(y)):
                continue
            for k in range(headings):
                pose = snap(Pose(float(x), float(y), float(-math.pi + 2 * math.pi * k / headings)))
                key = (round(pose.x, 3), round(pose.y, 3), round(pose.heading, 3))
                if key not in seen:
                    seen.add(key)
                    out.append(pose)
    return out
