"""What the learned tasks read from the exploration record: the views the agent gathered.

One place adapts the record for both ``view-localization`` and ``reconstruction``: the RGB view
of every step from the reset on (``ExplorationRecord.views``, kept because both tasks declare
``needs_views``), the agent's *estimated* pose of each, and the true start pose (ground truth,
to score relative to p0).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from core.errors import PluginValidationError, TaskUnavailable

if TYPE_CHECKING:
    from core.tasks import ExplorationRecord, GroundTruth


def gathered_views(record: ExplorationRecord, truth: GroundTruth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rgb (T+1, H, W, 3) uint8, estimated poses (T+1, 3), true start pose (3,))``."""
    if record.views is None:
        raise TaskUnavailable(missing="the gathered views in the exploration record (declare needs_views = True)")
    rgb = np.stack([np.asarray(v, np.uint8) for v in record.views.rgb])
    poses = np.asarray(record.estimated_poses, np.float64).reshape(-1, 3)
    if len(rgb) != len(poses):
        raise PluginValidationError(
            f"the exploration record holds {len(rgb)} views but {len(poses)} estimated poses; expected one pose per view"
        )
    return rgb, poses, np.asarray(truth.true_poses, np.float64).reshape(-1, 3)[0]


def gathered_depth(record: ExplorationRecord) -> np.ndarray:
    """``(T+1, H, W)`` float32 metres: the depth of every gathered view (as the agent measured it)."""
    if record.views is None:
        raise TaskUnavailable(missing="the gathered views in the exploration record (declare needs_views = True)")
    return np.stack([np.asarray(d, np.float32) for d in record.views.depth])
