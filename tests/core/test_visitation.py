"""The object-visitation criteria of SPEC section 6 against hand-made depth images."""

from __future__ import annotations

import math

import numpy as np

from core.types import CameraSpec, Pose
from core.visitation import objects_in_view

CAM = CameraSpec()


def _visited(centers, sizes, depth_value, pose=Pose(0.0, 0.0, 0.0), reference="centre"):
    depth = np.full((CAM.height, CAM.width), depth_value, np.float32)
    return objects_in_view(
        centers=np.array(centers, float),
        sizes=np.array(sizes, float),
        pose=pose,
        depth=depth,
        camera=CAM,
        reference=reference,
    ).tolist()


def test_distance_angle_and_depth_consistency():
    at_eye = CAM.height_m
    # in front at 2 m, depth reading 1.9 m: |1.9 - 2.0| < 0.3 -> visited
    assert _visited([[2.0, 0.0, at_eye]], [[0.2] * 3], 1.9) == [True]
    # something 1 m in front occludes it
    assert _visited([[2.0, 0.0, at_eye]], [[0.2] * 3], 1.0) == [False]
    # beyond 3 m
    assert _visited([[3.2, 0.0, at_eye]], [[0.2] * 3], 3.2) == [False]
    # 50 deg off-axis is inside 60 deg but outside the 90 deg image (45 deg half-FOV)
    a = math.radians(50)
    assert _visited([[2 * math.cos(a), 2 * math.sin(a), at_eye]], [[0.2] * 3], 2 * math.cos(a)) == [False]
    # 40 deg off-axis: inside the image; expected depth is d cos(theta)
    a = math.radians(40)
    assert _visited([[2 * math.cos(a), 2 * math.sin(a), at_eye]], [[0.2] * 3], 2 * math.cos(a)) == [True]
    # behind the agent
    assert _visited([[-1.0, 0.0, at_eye]], [[0.2] * 3], 1.0) == [False]
    # heading matters: facing +y, an object at (0, 2) is straight ahead
    assert _visited([[0.0, 2.0, at_eye]], [[0.2] * 3], 2.0, pose=Pose(0.0, 0.0, math.pi / 2)) == [True]


def test_large_objects_need_the_box_entry_reference():
    # A 1.6 m deep, 0.6 m high bed centred 2.4 m ahead: the ray to its centre enters through the
    # top face at z-depth 2.4 * (1.25 - 0.6) / (1.25 - 0.3) = 1.64 m, which is what depth reads.
    centers, sizes = [[2.4, 0.0, 0.3]], [[1.6, 1.0, 0.6]]
    depth = 2.4 * (CAM.height_m - 0.6) / (CAM.height_m - 0.3)
    assert _visited(centers, sizes, depth) == [False]  # paper default: |1.6 - 2.4| >= 0.3
    assert _visited(centers, sizes, depth, reference="box-entry") == [True]
