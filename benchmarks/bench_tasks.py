"""Quality and speed of the learned downstream tasks and the reconstruction reward.

1. Quality on the graph backend's procedural test split: exploration episodes (``--policy``,
   default ``frontier``, T = ``--steps``) on ``--test-scenes`` scenes; on each episode's record:
   view localization with trained R + P against the nearest-retrieval-only baseline (R alone,
   each query placed at its best retrieved views' estimated positions), PSR@{0.5, 1, 2} m; and
   reconstruction with the trained transformer against predicting the scene's most frequent
   concepts, precision@1..5. Mean +- std over episodes.
2. Speed: CPU (process) and wall time of one episode's evaluation of each task (median over the
   episodes; the first episode of a scene includes rendering its query views).
3. Speed: PPO rollout steps/s (the learner's policy forward and the env steps, one process,
   two envs) with the ``reconstruction`` reward vs ``smooth-coverage``, interleaved repeats;
   the ratio is what the issue asks (>= 0.5).

Usage: ``python benchmarks/bench_tasks.py --vl-checkpoint CKPT --rec-checkpoint CKPT
[--test-scenes 6] [--split test] [--episodes 1] [--steps 200] [--vl-option threshold=0.9]``. Checkpoints come from ``explore train
experiments/tasks_graph.yaml`` (RUN_DIR/checkpoints.json). On a shared machine, timings are
pessimistic; the script prints the load average it saw.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
from types import SimpleNamespace

import numpy as np
import torch
import yaml

from core.config import ComponentSpec, EnvSpec
from core.episode import EnvFactory
from core.plugins import get_registry
from explore_plugins.tasks.reconstruction.task import ReconstructionTask
from explore_plugins.tasks.view_localization.task import ViewLocalizationTask

BACKEND = ComponentSpec(id="graph", options={"source_backend": "pybullet", "progress": False})


def factory(*, scenes: list[str], steps: int, reward: ComponentSpec | None = None, landmarks: bool = False):
    return EnvFactory(backend=BACKEND, env=EnvSpec(profile="avd-like", max_steps=steps), reward=reward,
                      scenes=tuple(scenes), landmarks=landmarks, registry=get_registry())  # fmt: skip


def explore_episode(env, policy, *, scene: str, seed: int, steps: int):
    """One exploration episode; its record, scene and ground truth as the tasks get them."""
    obs, info = env.reset(seed=seed, options={"scene_id": scene})
    policy.reset(context=env.context, seed=seed)
    rgb, est, true = [obs["rgb"]], [info["estimated_pose"].as_array()], [info["true_pose"].as_array()]
    depth = [obs["depth"][..., 0]]
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(int(policy.act(observation=obs, info=info)))
        rgb.append(obs["rgb"])
        depth.append(obs["depth"][..., 0])
        est.append(info["estimated_pose"].as_array())
        true.append(info["true_pose"].as_array())
        if term or trunc:
            break
    record = SimpleNamespace(views=SimpleNamespace(rgb=rgb, depth=depth), estimated_poses=np.stack(est))
    scene_ns = SimpleNamespace(scene_id=scene, profile=env.profile, camera=env.camera)
    truth = SimpleNamespace(true_poses=np.stack(true), navgrid=env.context.navgrid,
                            landmark_views=env.context.extras["landmark_views"], render=env.backend.render)  # fmt: skip
    return record, scene_ns, truth


def quality(args) -> None:
    registry = get_registry()
    scenes = [f"graph:procedural-small/{args.split}-{i:03d}" for i in range(args.test_scenes)]
    env = factory(scenes=scenes, steps=args.steps, landmarks=True).build()
    policy = registry.instantiate("policy", args.policy, {}, "bench policy")
    tasks = {}
    vl_groups: list[tuple[str, list[str]]] = []  # (group title, row names: R + P rows, then retrieval only)
    if args.vl_checkpoint:
        vl_options = dict(parse_option(item) for item in args.vl_option)
        for threshold, top_k, radius in itertools.product(args.vl_thresholds, args.vl_top_k, args.vl_inlier_radius):
            options = {**vl_options, "threshold": threshold, "top_k": top_k, "inlier_radius_m": radius}
            title = f"threshold {threshold:g}, top_k {top_k}, inlier radius {radius:g} m"
            names = []
            for decoding, check in itertools.product(args.vl_beta_decodings, args.vl_depth_check):
                names.append(f"R + P (beta {decoding}{', depth check' if check else ''}), {title}")
                tasks[names[-1]] = ViewLocalizationTask(checkpoint=args.vl_checkpoint, **options,
                                                        beta_decoding=decoding, depth_check=check)  # fmt: skip
            names.append(f"retrieval only, {title}")
            tasks[names[-1]] = ViewLocalizationTask(checkpoint=args.vl_checkpoint, **options, retrieval_only=True)
            vl_groups.append((f"view localization, {title}", names))
        if args.vl_baseline:  # retrieval only at its own (val-tuned) settings, compared with every R + P row
            threshold, top_k, radius = args.vl_baseline
            tuned = f"retrieval only, threshold {threshold:g}, top_k {int(top_k)}, inlier radius {radius:g} m"
            tasks[tuned] = ViewLocalizationTask(checkpoint=args.vl_checkpoint, **vl_options, threshold=threshold,
                                                top_k=int(top_k), inlier_radius_m=radius, retrieval_only=True)  # fmt: skip
            vl_groups = [(title, [*names[:-1], tuned, names[-1]]) for title, names in vl_groups]
    if args.rec_checkpoint:
        tasks["transformer"] = ReconstructionTask(checkpoint=args.rec_checkpoint)
        if args.rec_paper_checkpoint:  # the same trainer with seen_prior: false
            tasks["transformer, no seen-concepts prior"] = ReconstructionTask(checkpoint=args.rec_paper_checkpoint)
        tasks["most frequent concepts"] = ReconstructionTask(checkpoint=args.rec_checkpoint,
                                                             predictor="frequent-concepts")  # fmt: skip
    values: dict[str, list[dict[str, float]]] = {k: [] for k in tasks}
    times: dict[str, list[float]] = {k: [] for k in tasks}
    cpu: dict[str, list[float]] = {k: [] for k in tasks}
    for scene in scenes:
        for e in range(args.episodes):
            record, scene_ns, truth = explore_episode(env, policy, scene=scene, seed=1000 + e, steps=args.steps)
            if not len(truth.landmark_views):
                print(f"{scene}: no landmark views, view localization skipped on it")
            for name, task in tasks.items():
                if "psr" in next(iter(task.value_range)) and not len(truth.landmark_views):
                    continue
                started, cpu_started = time.perf_counter(), time.process_time()
                values[name].append(task.evaluate(record=record, scene=scene_ns, truth=truth))
                times[name].append(time.perf_counter() - started)
                cpu[name].append(time.process_time() - cpu_started)
    env.close()
    print(f"\n{args.policy}, T = {args.steps}, {len(scenes)} {args.split} scenes x {args.episodes} episode(s)\n")
    rec_group = ("reconstruction", ["transformer", "most frequent concepts", "transformer, no seen-concepts prior"])
    for group, names in (*vl_groups, rec_group):
        names = [name for name in names if name in tasks and values[name]]
        if not names:
            continue
        keys = list(values[names[0]][0])
        print(f"| {group} | " + " | ".join(keys) + " | eval CPU s/episode (median, max) | wall s (median) |")
        print("|---|" + "---:|" * (len(keys) + 2))
        for name in names:
            rows = values[name]
            cells = [f"{np.mean([r[k] for r in rows]):.3f} ± {np.std([r[k] for r in rows]):.3f}" for k in keys]
            print(
                f"| {name} | " + " | ".join(cells) + f" | {np.median(cpu[name]):.2f}, {np.max(cpu[name]):.2f} "
                f"| {np.median(times[name]):.2f} |"
            )
        key = keys[1] if len(keys) > 1 else keys[0]  # PSR@1m / precision@2
        # view localization: every R + P row against retrieval only (the last row); reconstruction:
        # the transformer against the most frequent concepts
        if group == "reconstruction":
            comparisons = [(names[0], names[1])] if len(names) > 1 else []
        else:
            baselines = [name for name in names if name.startswith("retrieval only")]
            comparisons = [(n, b) for b in baselines for n in names if not n.startswith("retrieval only")]
        for name, baseline in comparisons:
            diff = [a[key] - b[key] for a, b in zip(values[name], values[baseline])]
            se = np.std(diff, ddof=1) / np.sqrt(len(diff)) if len(diff) > 1 else float("nan")
            short = name.split("), ")[0] + ")" if "), " in name else name
            print(
                f"\n{key}: {short} - {baseline} per episode: "
                f"mean {np.mean(diff):+.3f}, std {np.std(diff):.3f}, standard error {se:.3f}, "
                f"{sum(d > 0 for d in diff)} ahead / {sum(d < 0 for d in diff)} behind of n = {len(diff)}"
            )
        print()


def reward_throughput(args) -> None:
    """PPO's rollout phase (the learner's policy forward + env steps, one process) with each reward."""
    from explore_plugins.learning.policy_net import START_ACTION, ExplorationPolicyNet, PolicyNetConfig
    from explore_plugins.learning.rollout import obs_to_tensors
    from explore_plugins.learning.vec_env import make_vector_env

    scenes = [f"graph:procedural-small/train-{i:03d}" for i in range(2)]
    rewards = {
        "smooth-coverage": ComponentSpec(id="smooth-coverage", options={}),
        "reconstruction": ComponentSpec(id="reconstruction", options={"checkpoint": args.rec_checkpoint}),
    }
    torch.manual_seed(0)
    net = ExplorationPolicyNet(config=PolicyNetConfig()).eval()
    rates: dict[str, list[float]] = {k: [] for k in rewards}
    n = 2
    for _ in range(args.repeats):
        for name, spec in rewards.items():  # interleaved, so load changes hit both alike
            envs = make_vector_env(make_env=factory(scenes=scenes, steps=200, reward=spec), num_envs=n,
                                   vectorization="sync", seed=0)  # fmt: skip
            obs, _ = envs.reset(seed=list(range(n)))
            hidden, masks, prev = net.initial_state(batch=n), torch.zeros(n), np.full(n, START_ACTION)
            for _ in range(5):
                obs, *_ = envs.step(np.zeros(n, dtype=np.int64))
            started = time.perf_counter()
            for _ in range(args.throughput_steps // n):
                with torch.no_grad():
                    logits, _, hidden = net(obs_to_tensors(obs=obs, prev_action=prev), hidden, masks)
                actions = torch.distributions.Categorical(logits=logits).sample().numpy()
                obs, _, term, trunc, _ = envs.step(actions)
                done = term | trunc
                prev, masks = np.where(done, START_ACTION, actions), torch.from_numpy((~done).astype(np.float32))
            rates[name].append(n * (args.throughput_steps // n) / (time.perf_counter() - started))
            envs.close()
    smooth, recon = np.median(rates["smooth-coverage"]), np.median(rates["reconstruction"])
    print("| reward | PPO rollout steps/s (policy forward + env, median of repeats) |\n|---|---:|")
    print(f"| smooth-coverage | {smooth:.0f} |\n| reconstruction | {recon:.0f} |")
    print(f"\nratio reconstruction / smooth-coverage: {recon / smooth:.2f} (rates {rates})")


def parse_option(item: str) -> tuple[str, object]:
    key, _, value = item.partition("=")
    return key, yaml.safe_load(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vl-checkpoint", default=None, help="view-localization checkpoint (file or folder)")
    parser.add_argument("--rec-checkpoint", default=None, help="reconstruction checkpoint (file or folder)")
    parser.add_argument("--rec-paper-checkpoint", default=None, help="an extra row: one trained with seen_prior: false")
    parser.add_argument("--test-scenes", type=int, default=6, help="scenes of --split (the first N)")
    parser.add_argument("--split", default="test", choices=["train", "val", "test"], help="tune on val, report test")
    parser.add_argument("--vl-thresholds", type=float, nargs="+", default=[0.95],
                        help="retrieval score thresholds to evaluate (paper: 0.95; tune on --split val)")  # fmt: skip
    parser.add_argument("--vl-top-k", type=int, nargs="+", default=[10], help="retrievals per query to evaluate")
    parser.add_argument("--vl-inlier-radius", type=float, nargs="+", default=[0.5], help="RANSAC inlier radii, m")
    parser.add_argument("--vl-beta-decodings", nargs="+", default=["sign"], choices=["sign", "expected"],
                        help="R + P rows: how P's sign head sets beta's sign (docs/method.md)")  # fmt: skip
    parser.add_argument("--vl-depth-check", type=yaml.safe_load, nargs="+", default=[False],
                        help="R + P rows without / with the depth check (false true)")  # fmt: skip
    parser.add_argument("--vl-baseline", type=float, nargs=3, metavar=("THRESHOLD", "TOP_K", "RADIUS"),
                        help="also compare every R + P row with retrieval only at these (its val-tuned) settings")  # fmt: skip
    parser.add_argument("--vl-option", action="append", default=[], help="view-localization task option key=value")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--policy", default="frontier")
    parser.add_argument("--throughput-steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-quality", action="store_true")
    parser.add_argument("--skip-throughput", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"load average at start: {os.getloadavg()}")
    if not args.skip_quality:
        quality(args)
    if not args.skip_throughput and args.rec_checkpoint:
        reward_throughput(args)
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
