"""The ``reconstruction`` trainer: concepts by K-means, then the transformer on oracle trajectories.

1. Concepts: ``views_per_scene`` uniformly sampled views of each training scene, their features
   clustered into K = 30 (avd-like) / 50 (mp3d-like) centroids.
2. Data: ``episodes_per_scene`` exploration episodes per training scene driven by the ``expert``
   oracle (default ``oracle-random``) for the env's ``max_steps``; each keeps its views' concept
   similarities, the agent's estimated poses and the true start; each scene keeps its query grid.
3. Training: each step takes ``episodes_per_batch`` episodes, cuts each at a random multiple of
   ``cut_every`` steps (the paper trains on intermediate steps: every 20 avd / 100 mp3d) and
   minimises the mean KL over all the scene's queries with Adam (lr 1e-4 avd / 3e-5 mp3d).
   ``seen_prior`` (default true) adds the memory's concept histogram to the decoder's logits
   (docs/method.md, "Reconstruction: the seen-concepts prior"); false is the paper's model.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import torch

from core.errors import ConfigError
from core.interfaces import Reward, Trainer
from core.options import Opt, build_options
from core.profiles import get_profile
from explore_plugins.tasks.model_training import SupervisedBudget, enter_scene, run_supervised, training_scenes
from explore_plugins.tasks.reconstruction.concepts import ConceptSpace, view_features
from explore_plugins.tasks.reconstruction.model import ReconstructionConfig, ReconstructionModel, kl_loss, model_inputs
from explore_plugins.tasks.reconstruction.predictor import scene_queries
from explore_plugins.tasks.scene_views import pose_snapper, sample_views

KIND = "reconstruction"


@dataclass(frozen=True, kw_only=True)
class ReconstructionTrainerConfig(SupervisedBudget):
    """The ``reconstruction`` trainer's options (see the module doc)."""

    scenes: Annotated[int, Opt("training scenes (the first ones of the train split)", ge=1)] = 8
    views_per_scene: Annotated[int, Opt("uniformly sampled views per scene for the concept K-means", ge=1)] = 150
    episodes_per_scene: Annotated[int, Opt("expert exploration episodes recorded per scene", ge=1)] = 2
    expert: Annotated[str, Opt("id of the policy plugin whose trajectories are recorded")] = "oracle-random"
    episodes_per_batch: Annotated[int, Opt("episodes per mini-batch", ge=1)] = 8
    lr: Annotated[float | None, Opt("Adam learning rate", gt=0, profile="tasks.reconstruction_lr")] = None
    cut_every: Annotated[
        int | None,
        Opt("episodes are cut at random multiples of this many steps", ge=1, profile="tasks.reconstruction_cut_every"),
    ] = None
    width: Annotated[int, Opt("transformer width (even: 2 attention heads)", ge=2)] = 64
    seen_prior: Annotated[
        bool, Opt("add the gathered views' concept histograms to the decoder logits (false: the paper's model)")
    ] = True

    def __post_init__(self) -> None:
        if self.width % 2:
            raise ConfigError(
                f"trainer '{KIND}' option width: expected an even number (2 attention heads), got {self.width}"
            )


class ReconstructionTrainer(Trainer):
    """Trains the ``reconstruction`` task's concept space and transformer (see module doc). Its
    options are :class:`ReconstructionTrainerConfig` (``trainer.config``)."""

    id = KIND
    description = "trains the reconstruction concepts (K-means) and transformer on oracle trajectories"
    options_class = ReconstructionTrainerConfig

    def __init__(self, **options: Any) -> None:
        c: ReconstructionTrainerConfig = build_options(type(self), options, kind="trainer")
        self.config = self.budget = c
        self.scenes, self.views_per_scene, self.episodes_per_scene = c.scenes, c.views_per_scene, c.episodes_per_scene
        self.expert, self.episodes_per_batch, self.width = c.expert, c.episodes_per_batch, c.width
        self.lr, self.cut_every, self.seen_prior = c.lr, c.cut_every, c.seen_prior

    def _collect(self, env: Any, seed: int, registry: Any = None) -> tuple[ConceptSpace, list[dict[str, np.ndarray]]]:
        from core.interfaces import Policy
        from core.plugins import get_registry

        rng = np.random.default_rng([seed, 7002])
        scenes = training_scenes(env, self.scenes)
        features = []
        for scene_id in scenes:
            navgrid = enter_scene(env, scene_id)
            views = sample_views(backend=env.backend, navgrid=navgrid, count=self.views_per_scene, rng=rng)
            features.append(view_features(views.rgb))
        concepts = ConceptSpace.fit(np.concatenate(features), k=get_profile(env.profile).tasks.concepts_k, seed=seed)
        # The expert comes from the registry passed in with make_env (the runner's), if any.
        registry = registry if registry is not None else get_registry()
        expert = registry.instantiate(Policy, self.expert, {}, f"trainer '{KIND}' option expert")
        episodes = []
        for s, scene_id in enumerate(scenes):
            navgrid = enter_scene(env, scene_id)
            queries = scene_queries(render=env.backend.render, navgrid=navgrid, profile=env.profile,
                                    concepts=concepts, snap=pose_snapper(env.backend))  # fmt: skip
            if len(queries.poses) == 0:
                continue
            for _ in range(self.episodes_per_scene):
                episode_seed = int(rng.integers(2**31 - 1))
                obs, info = env.reset(seed=episode_seed, options={"scene_id": scene_id})
                expert.reset(context=env.context, seed=episode_seed)
                rgb, poses = [obs["rgb"]], [info["estimated_pose"].as_array()]
                true_start = info["true_pose"].as_array()
                for _ in range(env.max_steps):
                    obs, _, terminated, truncated, info = env.step(int(expert.act(observation=obs, info=info)))
                    rgb.append(obs["rgb"])
                    poses.append(info["estimated_pose"].as_array())
                    if terminated or truncated:
                        break
                memory, query = model_inputs(estimated_poses=np.stack(poses), query_poses=queries.poses,
                                             true_start=true_start)  # fmt: skip
                episodes.append({"similarities": concepts.similarities(view_features(np.stack(rgb))),
                                 "memory": memory, "queries": query, "targets": queries.targets,
                                 "scene": np.array(s)})  # fmt: skip
        if not episodes:
            raise ConfigError(f"trainer '{KIND}': no training scene has traversable query poses")
        return concepts, episodes

    def train(
        self, *, make_env: Any, policy_options: dict[str, Any], reward: Reward | None, output_dir: Path, seed: int
    ) -> Path:
        torch.manual_seed(seed)
        env = make_env(rank=0)
        try:
            profile = env.profile
            concepts, episodes = self._collect(env, seed, registry=getattr(make_env, "registry", None))
        finally:
            env.close()
        config = ReconstructionConfig(concepts=concepts.k, width=self.width, seen_prior=self.seen_prior)
        model = ReconstructionModel(config)
        lr = self.lr if self.lr is not None else get_profile(profile).tasks.reconstruction_lr
        opt = torch.optim.Adam(model.parameters(), lr=lr)
        cut_every = self.cut_every or get_profile(profile).tasks.reconstruction_cut_every
        k = concepts.k

        def step(iteration: int) -> dict[str, float]:
            rng = np.random.default_rng([seed, iteration, 7003])  # a resumed run draws the same batches
            picks = rng.integers(len(episodes), size=min(self.episodes_per_batch, len(episodes)))
            cuts = []
            for i in picks:
                n = len(episodes[i]["memory"])
                choices = np.arange(cut_every, n + 1, cut_every)
                cuts.append(int(rng.choice(choices)) if len(choices) else n)
            t_max, q_max = max(cuts), max(len(episodes[i]["queries"]) for i in picks)
            b = len(picks)
            sims, mem = torch.zeros(b, t_max, k), torch.zeros(b, t_max, 4)
            pad = torch.ones(b, t_max, dtype=torch.bool)
            queries, targets = torch.zeros(b, q_max, 4), torch.zeros(b, q_max, k)
            qmask = torch.zeros(b, q_max)
            for row, (i, t) in enumerate(zip(picks, cuts)):
                ep = episodes[i]
                sims[row, :t] = torch.from_numpy(ep["similarities"][:t])
                mem[row, :t] = torch.from_numpy(ep["memory"][:t])
                pad[row, :t] = False
                q = len(ep["queries"])
                queries[row, :q] = torch.from_numpy(ep["queries"])
                targets[row, :q] = torch.from_numpy(ep["targets"])
                qmask[row, :q] = 1.0
            loss = (kl_loss(model(sims, mem, queries, pad), targets) * qmask).sum() / qmask.sum()
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            return {"loss_kl": loss.item()}

        static = {"config": config.to_dict(), "concepts": concepts.to_state(), "profile": profile,
                  "episodes": len(episodes)}  # fmt: skip
        return run_supervised(kind=KIND, output_dir=output_dir, budget=self.budget, modules={"model": model},
                              optimisers={"model": opt}, step=step, static=static)  # fmt: skip
