"""The ``view-localization`` trainer: R and P on pose pairs of the training scenes.

Pairs are drawn once per run from ``scenes`` training scenes (pose-pair sampling of
:mod:`.pairs`: every acceptable pair on a viewpoint graph; the seed fixes them), then R (BCE on positives vs far negatives) and P
(``L_d + L_mag + L_sign``) are trained independently with Adam (lr 1e-4, weight decay 1e-5,
batch 128: the paper's settings) for ``iterations`` mini-batch steps each. The checkpoint holds
both networks and their config; :class:`~.task.ViewLocalizationTask` loads it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import torch
from torch.nn import functional as F

from core.errors import ConfigError
from core.interfaces import Reward, Trainer
from core.options import Opt, build_options
from core.profiles import get_profile
from explore_plugins.tasks.model_training import SupervisedBudget, enter_scene, run_supervised, training_scenes
from explore_plugins.tasks.view_localization.models import (
    POSE_FUSIONS,
    PosePredictor,
    RetrievalNet,
    ViewLocalizationConfig,
    views_to_tensor,
)
from explore_plugins.tasks.view_localization.pairs import PairSamplingConfig, scene_pairs

KIND = "view-localization"


@dataclass(frozen=True, kw_only=True)
class ViewLocalizationTrainerConfig(SupervisedBudget):
    """The ``view-localization`` trainer's options (paper Section 4.2: Adam 1e-4, weight decay 1e-5, batch 128)."""

    scenes: Annotated[
        int, Opt("training scenes to sample pose pairs from (the first ones of the train split)", ge=1)
    ] = 8
    anchors_per_scene: Annotated[int, Opt("anchor views sampled per scene", ge=1)] = 600
    batch_size: Annotated[int, Opt("pairs per mini-batch", ge=1)] = 128
    lr: Annotated[float, Opt("Adam learning rate", gt=0)] = 1e-4
    weight_decay: Annotated[float, Opt("Adam weight decay", ge=0)] = 1e-5
    image_px: Annotated[int, Opt("side of the square images the networks see, pixels", ge=1)] = 48
    feature_dim: Annotated[int, Opt("width of the image embedding", ge=1)] = 128
    pose_fusion: Annotated[
        str, Opt("P's encoder: siamese (the paper's) or early (the two views stacked)", choices=POSE_FUSIONS)
    ] = "siamese"
    pose_depth: Annotated[bool, Opt("give P the views' depth as a fourth channel (not the paper's)")] = False


class ViewLocalizationTrainer(Trainer):
    """Trains the retrieval network R and pairwise pose predictor P for ``view-localization``.
    Its options are :class:`ViewLocalizationTrainerConfig` (``trainer.config``)."""

    id = KIND
    description = "trains view localization's retrieval network R and pose predictor P on pose pairs"
    options_class = ViewLocalizationTrainerConfig

    def __init__(self, **options: Any) -> None:
        c: ViewLocalizationTrainerConfig = build_options(type(self), options, kind="trainer")
        self.config = self.budget = c
        self.scenes, self.anchors, self.batch_size = c.scenes, c.anchors_per_scene, c.batch_size
        self.lr, self.weight_decay = float(c.lr), float(c.weight_decay)
        self.image_px, self.feature_dim, self.pose_fusion = c.image_px, c.feature_dim, c.pose_fusion
        self.pose_depth = bool(c.pose_depth)

    def _data(self, env: Any, seed: int) -> dict[str, Any]:
        """The pairs of every training scene, as indices into one tensor of their views (network
        input size, float16; depth as a fourth channel, which R ignores)."""
        rng = np.random.default_rng([seed, 7001])
        sampling = PairSamplingConfig(depth_range=get_profile(env.profile).tasks.pair_depth_range_m)
        views, parts, offset = [], {"pi": [], "pj": [], "labels": [], "ni": [], "nj": []}, 0
        for scene_id in training_scenes(env, self.scenes):
            navgrid = enter_scene(env, scene_id)
            pairs = scene_pairs(backend=env.backend, navgrid=navgrid, anchors=self.anchors, config=sampling, rng=rng)
            # keep only the views some pair uses, at the networks' input size
            used, inverse = np.unique(np.concatenate([pairs.pair_i, pairs.pair_j, pairs.negative_i,
                                                      pairs.negative_j]).astype(int), return_inverse=True)  # fmt: skip
            if len(used):
                views.append(views_to_tensor(pairs.rgb[used], pairs.depth[used], image_px=self.image_px).half())
            cuts = np.cumsum([len(pairs.pair_i), len(pairs.pair_j), len(pairs.negative_i)])
            for key, index in zip(("pi", "pj", "ni", "nj"), np.split(inverse + offset, cuts)):
                parts[key].append(index)
            parts["labels"].append(pairs.labels)
            offset += len(used)
        data = {k: np.concatenate(v) for k, v in parts.items()}
        # Each pair read the other way round is a pair too: (j, i) with labels (d_j, d_i, -beta).
        data["pi"], data["pj"] = np.concatenate([data["pi"], data["pj"]]), np.concatenate([data["pj"], data["pi"]])
        swapped = data["labels"][:, [1, 0, 2]] * np.array([1.0, 1.0, -1.0])
        data["labels"] = np.concatenate([data["labels"], swapped])
        if len(data["labels"]) < 2 or len(data["ni"]) < 2:
            raise ConfigError(
                f"trainer '{KIND}': the training scenes gave {len(data['labels'])} pose pairs and "
                f"{len(data['ni'])} negatives; use more scenes or anchors_per_scene"
            )
        data["views"] = torch.cat(views)
        return data

    def train(
        self, *, make_env: Any, policy_options: dict[str, Any], reward: Reward | None, output_dir: Path, seed: int
    ) -> Path:
        torch.manual_seed(seed)
        env = make_env(rank=0)
        try:
            config = ViewLocalizationConfig(image_px=self.image_px, feature_dim=self.feature_dim,
                                            magnitude_bins=get_profile(env.profile).tasks.magnitude_bins,
                                            pose_fusion=self.pose_fusion, pose_depth=self.pose_depth)  # fmt: skip
            data = self._data(env, seed)
            profile = env.profile
        finally:
            env.close()
        retrieval, pose = RetrievalNet(config), PosePredictor(config)
        opt_r = torch.optim.Adam(retrieval.parameters(), lr=self.lr, weight_decay=self.weight_decay)
        opt_p = torch.optim.Adam(pose.parameters(), lr=self.lr, weight_decay=self.weight_decay)
        labels = torch.from_numpy(data["labels"]).float()
        n_pos, n_neg = len(labels), len(data["ni"])
        all_views, channels = data["views"], 4 if config.pose_depth else 3
        index = {key: torch.from_numpy(data[key]) for key in ("pi", "pj", "ni", "nj")}

        def images(key: str, rows: torch.Tensor, *, rgb_only: bool = False) -> torch.Tensor:
            return all_views[index[key][rows], : 3 if rgb_only else channels].float()

        batch = self.batch_size
        # Batches come from a generator of their own, so a resumed run draws what the first would have.

        def step(iteration: int) -> dict[str, float]:
            g = torch.Generator().manual_seed(seed * 1_000_003 + iteration)
            pos = torch.randint(n_pos, (min(batch, n_pos),), generator=g)
            neg = torch.randint(n_neg, (min(batch, n_neg),), generator=g)
            out = pose(images("pi", pos), images("pj", pos))
            p_loss, logs = pose.loss(out, labels[pos])
            opt_p.zero_grad()
            p_loss.backward()
            opt_p.step()
            half = max(1, batch // 2)
            a = torch.cat([images("pi", pos[:half], rgb_only=True), images("ni", neg[:half], rgb_only=True)])
            b = torch.cat([images("pj", pos[:half], rgb_only=True), images("nj", neg[:half], rgb_only=True)])
            target = torch.cat([torch.ones(len(pos[:half])), torch.zeros(len(neg[:half]))])
            logits = retrieval(a, b)
            r_loss = F.binary_cross_entropy_with_logits(logits, target)
            opt_r.zero_grad()
            r_loss.backward()
            opt_r.step()
            accuracy = float(((logits > 0).float() == target).float().mean())
            return {"loss_pose": p_loss.item(), "loss_retrieval": r_loss.item(), "retrieval_accuracy": accuracy,
                    **logs}  # fmt: skip

        static = {"config": config.to_dict(), "profile": profile, "pairs": n_pos, "negatives": n_neg}
        return run_supervised(kind=KIND, output_dir=output_dir, budget=self.budget,
                              modules={"retrieval": retrieval, "pose": pose},
                              optimisers={"retrieval": opt_r, "pose": opt_p}, step=step, static=static)  # fmt: skip
