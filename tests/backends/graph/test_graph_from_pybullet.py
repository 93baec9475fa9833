"""Building a graph scene from the real PyBullet backend (a small box room, low resolution)."""

import math
import warnings

import numpy as np

from backends.graph.backend import GraphBackend
from core.types import CameraSpec, MotionSpec, Pose


def test_box_room_graph_matches_pybullet_renders(tmp_path):
    cam = CameraSpec(width=24, height=18)
    backend = GraphBackend(camera=cam, motion=MotionSpec.avd_like(), cache_dir=str(tmp_path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        backend.load(scene_id="graph:procedural-box/2x2")
    g = backend.view_graph
    assert g.num_nodes >= 16  # a 2 m x 2 m free floor holds a 0.3 m lattice of ~6x6
    source = backend._make_source()
    pose = g.view_pose(g.num_nodes // 2, 4)
    want = source.render(pose=pose)
    got = backend.render(pose=Pose(pose.x + 0.01, pose.y - 0.01, pose.heading + math.radians(5)))  # snaps
    assert np.array_equal(got.rgb, want.rgb)
    assert np.allclose(got.depth, want.depth, atol=6e-4)
    assert backend.scenes(split="test")[:2] == ["graph:procedural-small/test-000", "graph:procedural-small/test-001"]
    grid = backend.navigability()
    assert all(grid.is_traversable(x, y) for x, y in g.positions)
    backend.close()
