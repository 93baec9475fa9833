"""Building a graph scene from a scene of another backend (``graph:procedural-small/test-003``).

The source backend loads its scene and provides its NavGrid; nodes are sampled on it and joined by
collision-free straight moves (:mod:`backends.graph.lattice`); every (node, heading) view is then
rendered once with ``source.render(pose=)`` — RGB, depth and instance ids — boxed per instance
(:mod:`backends.graph.objects`) and written to the HDF5 cache (:mod:`backends.graph.cache`) with a
rich progress bar. The NavGrid stored with the scene is the source grid restricted to the region
reachable from the graph, so geodesics agree with what the agent can reach.
"""

from __future__ import annotations

import zlib
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from backends.graph.cache import CacheWriter
from backends.graph.lattice import build_lattice_graph
from backends.graph.objects import boxes_from_instances
from core.errors import SceneLoadError
from core.interfaces import SceneBackend
from core.navgrid import NavGrid
from core.types import CameraSpec


def scene_seed(scene_id: str) -> int:
    """A stable per-scene seed (CRC-32 of the id) for the lattice jitter."""
    return zlib.crc32(scene_id.encode()) & 0x7FFFFFFF


def make_progress(*, enabled: bool) -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        disable=not enabled,
        transient=True,
    )


def build_from_source(
    *,
    source: SceneBackend,
    source_scene_id: str,
    scene_id: str,
    path: Path,
    params: dict[str, Any],
    camera: CameraSpec,
    progress: bool = True,
) -> Path:
    """Render every view of ``source_scene_id`` on a fresh lattice graph into the cache at ``path``."""
    source.load(scene_id=source_scene_id)
    navgrid = source.navigability()
    graph = build_lattice_graph(
        navgrid=navgrid,
        spacing=float(params["spacing"]),
        num_headings=int(params["num_headings"]),
        jitter=float(params["jitter"]),
        seed=scene_seed(scene_id),
        scene_id=scene_id,
    )
    reach = navgrid.reachable_from(*graph.positions[0])
    nav = NavGrid(
        traversable=navgrid.traversable & reach,
        origin=navgrid.origin,
        cell_size=navgrid.cell_size,
        floor_z=navgrid.floor_z,
    )
    first = source.render(pose=graph.view_pose(0, 0))
    writer = CacheWriter(
        path=path,
        scene_id=scene_id,
        params=params,
        graph=graph,
        navgrid=nav,
        objects=list(source.objects()),
        camera=camera,
        with_semantic=first.semantic is not None,
        compression=str(params.get("compression", "lzf")),
    )
    try:
        with make_progress(enabled=progress) as bar:
            task = bar.add_task(f"graph {scene_id}", total=graph.num_views)
            for node in range(graph.num_nodes):
                obs = [
                    first if node == 0 and k == 0 else source.render(pose=graph.view_pose(node, k))
                    for k in range(graph.num_headings)
                ]
                depth = np.stack([np.asarray(o.depth, dtype=np.float32) for o in obs])
                sem = None if first.semantic is None else np.stack([np.asarray(o.semantic) for o in obs])
                boxes = [
                    boxes_from_instances(semantic=sem[k], depth=depth[k]) if sem is not None else np.zeros((0, 6))
                    for k in range(graph.num_headings)
                ]
                writer.write_views(
                    start=graph.view_index(node, 0),
                    rgb=np.stack([np.asarray(o.rgb) for o in obs]),
                    depth_m=depth,
                    semantic=sem,
                    boxes=boxes,
                )
                bar.advance(task, graph.num_headings)
        return writer.finish()
    except BaseException:
        writer.abort()
        raise


def check_source_id(scene_id: str) -> None:
    if not scene_id or scene_id.startswith(("graph:", "avd:")):
        raise SceneLoadError(f"graph scene {scene_id!r}: expected a source backend scene id after 'graph:'")
