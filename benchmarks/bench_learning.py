"""Evidence that learning works: PPO on smooth-coverage over graph scenes, against two baselines.

1. Throughput of the learner's rollouts with ``--num-envs`` processes (AsyncVectorEnv, shared
   memory) and in one process (SyncVectorEnv), policy forward included, no updates: the baseline
   is the project's target of 400 steps/s on the graph backend; then training throughput (rollouts +
   PPO updates) as the trainer logs it.
2. PPO training with the ``smooth-coverage`` reward on ``graph:procedural-small/train-*`` scenes,
   time-boxed by ``--minutes``.
3. Evaluation at T = 200 on test scenes of the learned policy (seeded sampling) against
   ``random-actions`` and ``forward-action-plus``: ground-truth seen area (m^2, the env's
   ``gt_seen_area``), mean +- std over episodes.

Usage: ``python benchmarks/bench_learning.py [--minutes 10] [--train-scenes 4] [--test-scenes 3]
[--episodes 2] [--write docs/benchmarks.md]``; ``--write`` appends/replaces the "Learning" section.
``--throughput-only`` measures just the rollout-throughput grid (old vs batched workers).
On a shared 2-core machine numbers are pessimistic; the script says what it ran.
"""

from __future__ import annotations

import argparse
import platform
import re
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from core.config import ComponentSpec, EnvSpec
from core.episode import EnvFactory
from core.plugins import get_registry
from explore_plugins.learning.checkpoint import read_checkpoint
from explore_plugins.learning.policy_net import START_ACTION, ExplorationPolicyNet, PolicyNetConfig
from explore_plugins.learning.ppo import PPOTrainer
from explore_plugins.learning.rollout import obs_to_tensors
from explore_plugins.learning.vec_env import make_vector_env

TARGET_STEPS_PER_S = 400.0


def factory(*, scenes: list[str], max_steps: int, reward: str | None) -> EnvFactory:
    return EnvFactory(
        backend=ComponentSpec(id="graph", options={"source_backend": "pybullet", "progress": False}),
        env=EnvSpec(profile="avd-like", max_steps=max_steps, resolution=84),
        reward=ComponentSpec(id=reward, options={}) if reward else None,
        scenes=tuple(scenes),
        seed=0,
    )


def prebuild(scenes: list[str]) -> float:
    """Build each scene's view cache once here, so workers only read them."""
    started = time.perf_counter()
    env = factory(scenes=scenes, max_steps=10, reward=None)()
    for scene in scenes:
        env.reset(seed=0, options={"scene_id": scene})
    env.close()
    return time.perf_counter() - started


def rollout_throughput(
    *, scenes: list[str], num_envs: int, vectorization: str, steps: int, policy_options: dict, num_workers: int = 2
) -> float:
    """Env steps/s of rollouts with the policy's forward pass (what PPO's phase 1 does)."""
    envs = make_vector_env(
        make_env=factory(scenes=scenes, max_steps=200, reward="smooth-coverage"),
        num_envs=num_envs,
        vectorization=vectorization,
        seed=0,
        num_workers=num_workers,
    )
    torch.set_num_threads(1)
    net = ExplorationPolicyNet(config=PolicyNetConfig.from_options(policy_options)).eval()
    obs, _ = envs.reset(seed=list(range(num_envs)))
    hidden, masks = net.initial_state(batch=num_envs), torch.zeros(num_envs)
    prev = np.full(num_envs, START_ACTION)
    for _ in range(10):  # warm-up: first views decoded, processes settled
        obs, *_ = envs.step(np.zeros(num_envs, dtype=np.int64))
    started = time.perf_counter()
    for _ in range(steps // num_envs):
        with torch.no_grad():
            logits, _, hidden = net(obs_to_tensors(obs=obs, prev_action=prev), hidden, masks)
        actions = torch.distributions.Categorical(logits=logits).sample().numpy()
        obs, _, term, trunc, _ = envs.step(actions)
        done = term | trunc
        prev, masks = np.where(done, START_ACTION, actions), torch.from_numpy((~done).astype(np.float32))
    rate = (steps // num_envs) * num_envs / (time.perf_counter() - started)
    envs.close()
    return rate


CPU_NET = {"downsample": 3, "fused_dim": 256, "hidden_dim": 256, "head_dim": 128}


def throughput_grid(*, scenes: list[str], steps: int) -> None:
    """Rollout steps/s (policy forward included) for each vectorization x envs x net, as Markdown rows."""
    print("| vectorization | processes x envs each | net | steps/s |\n|---|---|---|---|")
    for net_name, options in (("paper size, 84x84 inputs", {}), ("CPU net (pool 3x, 256-D)", CPU_NET)):
        for vectorization, per_worker in (("async", 1), ("batched", 1), ("batched", 4), ("batched", 8),
                                          ("batched", 16)):  # fmt: skip
            num_envs = 2 * per_worker
            rate = rollout_throughput(
                scenes=scenes,
                num_envs=num_envs,
                vectorization=vectorization,
                steps=max(steps, 30 * num_envs),
                policy_options=options,
                num_workers=2,
            )
            print(f"| {vectorization} | 2 x {per_worker} | {net_name} | {rate:.0f} |", flush=True)


def evaluate(*, policy_id: str, options: dict, scenes: list[str], episodes: int) -> list[float]:
    """Ground-truth seen area (m^2) after 200 steps, one value per (scene, episode)."""
    registry = get_registry()
    env = factory(scenes=scenes, max_steps=200, reward=None)()
    areas = []
    for scene in scenes:
        for episode in range(episodes):
            seed = 1000 + episode
            obs, info = env.reset(seed=seed, options={"scene_id": scene})
            policy = registry.instantiate("policy", policy_id, {}, injected=options)
            policy.reset(context=env.context, seed=seed)
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(policy.act(observation=obs, info=info))
                done = terminated or truncated
            areas.append(float(info["gt_seen_area"]))
    env.close()
    return areas


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="PPO training time box")
    parser.add_argument("--train-scenes", type=int, default=4)
    parser.add_argument("--test-scenes", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=2, help="episodes per test scene and method")
    parser.add_argument("--num-envs", type=int, default=2)
    parser.add_argument("--throughput-steps", type=int, default=1000)
    parser.add_argument("--small-net", action="store_true", help="a narrower GRU/heads (faster updates on CPU)")
    parser.add_argument(
        "--throughput-only",
        action="store_true",
        help="only the rollout-throughput grid: old design (AsyncVectorEnv, 1 env per process) vs "
        "'batched' 2 workers x k envs, paper-size net and the CPU net of "
        "experiments/ppo_smooth_coverage_cpu.yaml",
    )
    parser.add_argument("--output", default=None, help="training folder (default: a temp dir)")
    parser.add_argument("--write", default=None, help="append/replace the 'Learning' section of this Markdown file")
    args = parser.parse_args()

    train = [f"graph:procedural-small/train-{i:03d}" for i in range(args.train_scenes)]
    test = [f"graph:procedural-small/test-{i:03d}" for i in range(args.test_scenes)]
    policy_options = {"hidden_dim": 128, "fused_dim": 128, "head_dim": 64} if args.small_net else {}
    build_s = prebuild(train + test)
    print(f"caches ready in {build_s:.1f} s")
    if args.throughput_only:
        throughput_grid(scenes=train, steps=args.throughput_steps)
        return

    rates = {v: rollout_throughput(scenes=train, num_envs=args.num_envs if v == "async" else 1, vectorization=v,
                                   steps=args.throughput_steps, policy_options=policy_options)
             for v in ("async", "sync")}  # fmt: skip
    print(f"rollout steps/s: {args.num_envs} processes {rates['async']:.0f}, one process {rates['sync']:.0f} "
          f"(target {TARGET_STEPS_PER_S:.0f})")  # fmt: skip

    output = Path(args.output or tempfile.mkdtemp(prefix="bench-learning-"))
    trainer = PPOTrainer(total_steps=10**9, time_budget_minutes=args.minutes, num_envs=args.num_envs,
                         rollout_length=50, num_mini_batch=2, checkpoint_every=10, lr=2.5e-4)  # fmt: skip
    started = time.perf_counter()
    checkpoint = trainer.train(make_env=factory(scenes=train, max_steps=200, reward="smooth-coverage"),
                               policy_options=policy_options, reward=None, output_dir=output, seed=0)  # fmt: skip
    wall = time.perf_counter() - started
    payload = read_checkpoint(path=checkpoint)
    train_rate = trainer.last_loop.last_logs["perf/steps_per_s"]
    print(
        f"trained {payload['env_steps']} steps, {payload['update']} updates in {wall:.0f} s ({train_rate:.0f} steps/s)"
    )

    results = {
        "ppo smooth-coverage (learned)": evaluate(policy_id="learned", options={"checkpoint": str(checkpoint)},
                                                  scenes=test, episodes=args.episodes),
        "random-actions": evaluate(policy_id="random-actions", options={}, scenes=test, episodes=args.episodes),
        "forward-action-plus": evaluate(policy_id="forward-action-plus", options={}, scenes=test,
                                        episodes=args.episodes),
    }  # fmt: skip
    for name, areas in results.items():
        print(f"{name:32s} area seen at T=200: {np.mean(areas):6.2f} +- {np.std(areas):5.2f} m^2 (n={len(areas)})")

    if args.write:
        lines = [
            "## Learning",
            "",
            f"`python benchmarks/bench_learning.py --minutes {args.minutes:g} --train-scenes {args.train_scenes} "
            f"--test-scenes {args.test_scenes} --episodes {args.episodes}{' --small-net' if args.small_net else ''}` "
            f"on {platform.machine()}, torch CPU, 2 shared CPU cores (other engineers' jobs running: "
            "timings are pessimistic).",
            "",
            "| measurement | value | baseline / note |",
            "|---|---|---|",
            f"| rollout throughput, {args.num_envs} processes (AsyncVectorEnv), policy forward incl. | "
            f"{rates['async']:.0f} steps/s | target {TARGET_STEPS_PER_S:.0f} |",
            f"| rollout throughput, one process (SyncVectorEnv) | {rates['sync']:.0f} steps/s | "
            f"async/sync = {rates['async'] / rates['sync']:.2f}x |",
            f"| PPO training throughput (rollouts + 4-epoch updates) | {train_rate:.0f} steps/s | "
            f"{payload['env_steps']} steps, {payload['update']} updates in {wall:.0f} s |",
        ]
        for name, areas in results.items():
            lines.append(f"| {name}: area seen at T=200 | {np.mean(areas):.2f} +- {np.std(areas):.2f} m^2 | "
                         f"{len(areas)} episodes on {len(test)} test scenes |")  # fmt: skip
        section = "\n".join(lines) + "\n"
        path = Path(args.write)
        text = path.read_text() if path.exists() else "# Benchmarks\n"
        if "## Learning" in text:
            text = re.sub(r"## Learning\n.*?(?=\n## |\Z)", section, text, flags=re.S)
        else:
            text = text.rstrip("\n") + "\n\n" + section
        path.write_text(text)


if __name__ == "__main__":
    main()
