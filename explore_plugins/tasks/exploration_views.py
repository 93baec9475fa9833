"""What the learned tasks read from the exploration record: the views the agent gathered.

One place adapts the record's layout for both ``view-localization`` and ``reconstruction``: the
RGB view of every step (from the reset on), the agent's *estimated* pose of each, and the true
start pose (to score relative to p0).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from core.errors import PluginValidationError


def gathered_views(record: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rgb (T, H, W, 3) uint8, estimated poses (T, 3), true start pose (3,))`` of a record."""
    rgb = getattr(record, "rgb", None)
    if rgb is None:
        raise PluginValidationError(
            "the exploration record holds no gathered views (rgb per step); the learned tasks need them"
        )
    rgb = np.asarray(rgb, np.uint8)
    poses = np.asarray(record.estimated_poses, np.float64).reshape(-1, 3)
    if len(rgb) != len(poses):
        raise PluginValidationError(
            f"the exploration record holds {len(rgb)} views but {len(poses)} estimated poses; expected one pose per view"
        )
    return rgb, poses, np.asarray(record.true_poses, np.float64).reshape(-1, 3)[0]
