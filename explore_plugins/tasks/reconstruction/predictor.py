"""A trained reconstruction model ready for use (task and reward), and the query set of a scene.

Query views lie on the profile's pose grid (1 m x 4 headings avd-like, 2 m x 3 headings
mp3d-like; paper appendix); their true concepts come from the rendered view. Queries are ground
truth: the task scores with them and the reward uses them as the paper does (hidden from the
policy).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from core.navgrid import NavGrid
from core.profiles import get_profile
from core.types import Pose
from explore_plugins.tasks.model_training import load_task_checkpoint
from explore_plugins.tasks.reconstruction.concepts import ConceptSpace, view_features
from explore_plugins.tasks.reconstruction.model import ReconstructionConfig, ReconstructionModel, kl_loss
from explore_plugins.tasks.scene_views import Render, grid_query_poses, render_views


@dataclass(frozen=True)
class SceneQueries:
    """Query poses (Q, 3) world, and their true concept distributions (Q, K)."""

    poses: np.ndarray
    targets: np.ndarray


def scene_queries(
    *, render: Render, navgrid: NavGrid, profile: str, concepts: ConceptSpace,
    snap: Callable[[Pose], Pose] = lambda p: p,
) -> SceneQueries:  # fmt: skip
    """The query poses of a scene and their true concepts, rendered with ``render(pose=)``;
    ``snap`` maps a grid pose to the pose ``render`` shows (graph backends snap to a view)."""
    constants = get_profile(profile).tasks  # the query grid: spacing (m), headings per point
    spacing, headings = constants.query_spacing_m, constants.query_headings
    poses = grid_query_poses(navgrid=navgrid, spacing_m=spacing, headings=headings, snap=snap)
    views = render_views(render, poses)
    return SceneQueries(poses=views.poses, targets=concepts.targets(view_features(views.rgb)))


class Reconstructor:
    """The concept space and transformer of a ``reconstruction`` checkpoint."""

    def __init__(self, *, checkpoint: Path) -> None:
        state = load_task_checkpoint(checkpoint, kind="reconstruction")
        self.config = ReconstructionConfig(**state["config"])
        self.concepts = ConceptSpace.from_state(state["concepts"])
        self.profile = str(state["profile"])
        self.model = ReconstructionModel(self.config)
        self.model.load_state_dict(state["models"]["model"])
        self.model.eval()

    @torch.inference_mode()
    def log_probs(self, *, similarities: np.ndarray, memory_codes: np.ndarray, query_codes: np.ndarray) -> np.ndarray:
        """(Q, K) concept log-probabilities of the queries given one memory."""
        out = self.model(
            torch.from_numpy(np.asarray(similarities, np.float32))[None],
            torch.from_numpy(np.asarray(memory_codes, np.float32))[None],
            torch.from_numpy(np.asarray(query_codes, np.float32))[None],
        )
        return out[0].numpy()

    def losses(self, log_probs: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """(Q,) KL(C || C_hat) per query."""
        return kl_loss(torch.from_numpy(log_probs), torch.from_numpy(np.asarray(targets, np.float32))).numpy()
