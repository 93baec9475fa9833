"""What the learned tasks read from the exploration record: the views the agent gathered.

One place adapts the record for both ``view-localization`` and ``reconstruction``: the RGB view
of every step from the reset on (``ExplorationRecord.views``, kept because both tasks declare
``needs_views``), the agent's *estimated* pose of each, and the true start pose (ground truth,
to score relative to p0).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from core.errors import PluginValidationError


def gathered_views(record: Any, truth: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rgb (T+1, H, W, 3) uint8, estimated poses (T+1, 3), true start pose (3,))``."""
    if record.views is None:
        raise PluginValidationError(
            "the exploration record holds no gathered views; the task must declare needs_views = True"
        )
    rgb = np.stack([np.asarray(v, np.uint8) for v in record.views.rgb])
    poses = np.asarray(record.estimated_poses, np.float64).reshape(-1, 3)
    if len(rgb) != len(poses):
        raise PluginValidationError(
            f"the exploration record holds {len(rgb)} views but {len(poses)} estimated poses; expected one pose per view"
        )
    return rgb, poses, np.asarray(truth.true_poses, np.float64).reshape(-1, 3)[0]
