"""The view localizer L: retrieval with R, pairwise poses with P, composition and RANSAC.

For each query view: R scores every view of the episodic memory (the views the agent gathered,
in step order), the scores are median-filtered over time (size 3), views scoring above the
threshold (0.95) are kept and the ``top_k`` best retrieved; P predicts the query's pose in each
retrieved view's frame, which is composed with that view's stored (estimated) pose; RANSAC over
the candidates gives the position. A query with nothing above the threshold has no prediction
(it fails PSR at every radius). ``retrieval_only`` skips P: the candidates are the retrieved
views' own positions (the nearest-retrieval baseline of docs/benchmarks.md). A P trained with
``pose_depth`` also reads the views' depth images (memory and query). With ``depth_check``
(docs/method.md) each retrieved pair's candidate is the best of a few hypotheses built from P's
output (P's pose, P's pose with beta's sign flipped, the retrieved view's own position turned by
0 or +-beta), judged by how well the retrieved view's depth scan, moved by the hypothesis, fits the
query's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from explore_plugins.tasks.model_training import load_task_checkpoint
from explore_plugins.tasks.view_localization.geometry import (
    compose,
    depth_scan,
    ransac_position,
    relative_pose_from_focus,
    scan_residuals,
    select_retrievals,
    smoothed_scores,
)
from explore_plugins.tasks.view_localization.models import (
    BETA_DECODINGS,
    PosePredictor,
    RetrievalNet,
    ViewLocalizationConfig,
    images_to_tensor,
    views_to_tensor,
)


@dataclass(frozen=True)
class LocalizerSettings:
    """The localizer's knobs (paper: median filter 3, threshold 0.95; ``beta_decoding`` see
    :meth:`PosePredictor.decode`)."""

    threshold: float = 0.95
    top_k: int = 10
    median_size: int = 3
    inlier_radius_m: float = 0.5
    retrieval_only: bool = False
    beta_decoding: str = "sign"
    depth_check: bool = False  # choose each pair's hypothesis by depth-scan fit (not the paper's)
    hfov_deg: float = 90.0  # the views' camera (depth_check unprojects the scans with it)
    max_depth_m: float = 10.0
    check_cap_m: float = 1.0  # depth_check: a scan point's misfit is capped here

    def __post_init__(self) -> None:
        if self.beta_decoding not in BETA_DECODINGS:
            raise ValueError(f"beta_decoding: expected one of {BETA_DECODINGS}, got {self.beta_decoding!r}")


class ViewLocalizer:
    """R and P from a ``view-localization`` checkpoint, ready to localize queries."""

    def __init__(self, *, checkpoint: Path, settings: LocalizerSettings) -> None:
        state = load_task_checkpoint(checkpoint, kind="view-localization")
        self.config = ViewLocalizationConfig(**state["config"])
        self.retrieval, self.pose = RetrievalNet(self.config), PosePredictor(self.config)
        self.retrieval.load_state_dict(state["models"]["retrieval"])
        self.pose.load_state_dict(state["models"]["pose"])
        self.retrieval.eval()
        self.pose.eval()
        self.settings = settings

    @property
    def needs_depth(self) -> bool:
        """Whether :meth:`localize` needs the views' depth (a P trained with ``pose_depth``)."""
        return (self.config.pose_depth or self.settings.depth_check) and not self.settings.retrieval_only

    @torch.no_grad()
    def localize(
        self,
        *,
        memory_rgb: np.ndarray,
        memory_poses: np.ndarray,
        query_rgb: np.ndarray,
        memory_depth: np.ndarray | None = None,
        query_depth: np.ndarray | None = None,
    ) -> np.ndarray:
        """(Q, 2) predicted positions (NaN where nothing was retrieved), in the frame of
        ``memory_poses`` (M, 3). ``memory_depth`` (M, H, W) and ``query_depth`` (Q, H, W), metres,
        are needed where :attr:`needs_depth`."""
        s = self.settings
        out = np.full((len(query_rgb), 2), np.nan)
        if len(memory_rgb) == 0 or len(query_rgb) == 0:
            return out
        px = self.config.image_px
        mem_x, query_x = images_to_tensor(memory_rgb, image_px=px), images_to_tensor(query_rgb, image_px=px)
        mem_r, query_r = self.retrieval.encoder(mem_x), self.retrieval.encoder(query_x)
        m, q = len(mem_r), len(query_r)
        logits = self.retrieval.pair_logits(mem_r.repeat(q, 1), query_r.repeat_interleave(m, dim=0))
        scores = torch.sigmoid(logits).view(q, m).numpy()
        picks = [select_retrievals(smoothed_scores(scores[i], size=s.median_size), threshold=s.threshold,
                                   top_k=s.top_k) for i in range(q)]  # fmt: skip
        pairs = [(i, j) for i, idx in enumerate(picks) for j in idx]
        if not pairs:
            return out
        qi = np.array([p[0] for p in pairs])
        mj = np.array([p[1] for p in pairs])
        if s.retrieval_only:
            candidates = memory_poses[mj, :2]
        else:
            if self.needs_depth and (memory_depth is None or query_depth is None):
                raise ValueError(
                    "this localizer reads depth (pose_depth or depth_check): pass memory_depth and query_depth"
                )
            if self.config.pose_depth:
                mem_x = views_to_tensor(memory_rgb, memory_depth, image_px=px)
                query_x = views_to_tensor(query_rgb, query_depth, image_px=px)
            heads = self.pose(mem_x[mj], query_x[qi])
            focus = self.pose.decode(heads, beta_decoding=s.beta_decoding).numpy().astype(np.float64)
            relative = relative_pose_from_focus(focus[:, 0], focus[:, 1], focus[:, 2])
            if s.depth_check:
                relative = self._checked(relative, focus, np.asarray(memory_depth)[mj], np.asarray(query_depth)[qi])
            candidates = compose(memory_poses[mj], relative)[:, :2]
        for i in range(q):
            mine = candidates[qi == i]
            if len(mine):
                out[i] = ransac_position(mine, inlier_radius=s.inlier_radius_m)
        return out

    def _checked(self, relative: np.ndarray, focus: np.ndarray, memory_depth: np.ndarray,
                 query_depth: np.ndarray) -> np.ndarray:  # fmt: skip
        """(K, 3) per pair, the hypothesis whose moved depth scan fits the query's best, of: no
        move, a turn by +-beta in place, P's pose and P's pose with beta's sign flipped (ties go to
        the earlier, so an uninformative check keeps the retrieved view's position)."""
        s = self.settings
        beta = focus[:, 2]
        zeros = np.zeros_like(beta)
        flipped = relative_pose_from_focus(focus[:, 0], focus[:, 1], -beta)
        hypotheses = np.stack([np.column_stack([zeros, zeros, zeros]), np.column_stack([zeros, zeros, beta]),
                               np.column_stack([zeros, zeros, -beta]), relative, flipped], axis=1)  # fmt: skip
        ref = depth_scan(memory_depth, hfov_deg=s.hfov_deg, max_depth=s.max_depth_m)
        qry = depth_scan(query_depth, hfov_deg=s.hfov_deg, max_depth=s.max_depth_m)
        misfit = scan_residuals(ref, qry, hypotheses, cap_m=s.check_cap_m)
        return hypotheses[np.arange(len(beta)), np.argmin(misfit, axis=1)]
