"""PointNav benchmarks on the graph backend (avd-like): evaluation speed and difficult-goal counts.

1. Speed: one PointNav evaluation = one navigation of T_nav = 200 steps on a frozen exploration
   map (the map a 200-step frontier exploration built), single-threaded. The success radius is
   set below 0 so the agent never calls STOP and every evaluation runs all 200 steps (planning
   each step near the goal, as a long navigation does). The target is under 1 s on one core.
   Wall and CPU (process) time are both printed: on a shared machine CPU time is the steadier.
2. Difficult goals: for the episode starts of ``experiments/pointnav_graph.yaml`` (seeds 0-1,
   episodes 0-1 per scene), how many of the tested candidate goals are difficult, and the time
   the search takes (done once per scene and start, then cached).

Run: ``taskset -c 1 python benchmarks/bench_pointnav.py [--scenes 6] [--repeats 3]``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core: set before numpy loads its BLAS

import argparse
import time
import warnings

import cv2
import numpy as np

from core.env import ExplorationEnv
from core.runner import episode_spec
from core.tasks import record_exploration
from explore_plugins.baselines.frontier import FrontierPolicy
from explore_plugins.tasks.difficult_episodes import find_goals
from explore_plugins.tasks.pointnav import PointNavTask, navigate

cv2.setNumThreads(1)


def explore(env: ExplorationEnv, scene: str, seed: int, steps: int):
    obs, info = env.reset(seed=seed, options={"scene_id": scene})
    policy = FrontierPolicy()
    policy.reset(context=env.context, seed=seed)
    actions = []
    for _ in range(steps):
        action = policy.act(observation=obs, info=info)
        actions.append(action)
        obs, _, _, _, info = env.step(action)
    # Replay the same actions into a record (deterministic env): what the runner hands a task.
    return record_exploration(env=env, actions=actions, seed=seed, scene_id=scene)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--t-nav", type=int, default=200)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    scenes = [f"graph:procedural-small/test-{i:03d}" for i in range(args.scenes)]
    env = ExplorationEnv(backend="graph", backend_options={"source_backend": "pybullet"}, scenes=scenes,
                         profile="avd-like", max_steps=200)  # fmt: skip
    task = PointNavTask()

    # 1. speed
    record, scene, truth = explore(env, scenes[0], seed=0, steps=200)
    start = record.start_pose
    goals = task.cache.goals(scene_id=scenes[0], navgrid=truth.navgrid, start=(start.x, start.y), count=3,
                             criterion=task.criterion(profile="avd-like"), standable=lambda x, y: truth.standable(x=x, y=y))  # fmt: skip
    walls, cpus = [], []
    for k in range(args.repeats):
        for goal in goals:
            w, c = time.perf_counter(), time.process_time()
            result = navigate(occupancy=record.occupancy, start=start, goal=(goal.x, goal.y), scene=scene, truth=truth,
                              t_nav=args.t_nav, success_radius_m=-1.0, update_map=False, seed=k)  # fmt: skip
            walls.append(time.perf_counter() - w)
            cpus.append(time.process_time() - c)
            assert result.steps == args.t_nav, result
    print(f"pointnav evaluation, T_nav {args.t_nav}, graph {scenes[0]} (frontier map, {record.occupancy.seen_area:.1f}"
          f" m^2 seen): wall median {np.median(walls):.3f} s (max {max(walls):.3f}), CPU median "
          f"{np.median(cpus):.3f} s (max {max(cpus):.3f}) over {len(walls)} evaluations; target < 1 s")  # fmt: skip

    # 2. difficult goals per scene
    criterion = task.criterion(profile="avd-like")
    total = found = 0
    for scene_id in scenes:
        counts, times = [], []
        for seed in (0, 1):
            for index in (0, 1):
                spec = episode_spec(scene_id=scene_id, seed=seed, episode_index=index)
                env.reset(seed=spec.seed, options={"scene_id": scene_id})
                p0 = env.context.episode.start_pose
                t = time.perf_counter()
                candidates = find_goals(navgrid=env.context.navgrid, scene_id=scene_id, start=(p0.x, p0.y),
                                        count=criterion.candidates, criterion=criterion)  # fmt: skip
                times.append(time.perf_counter() - t)
                counts.append(sum(g.difficult for g in candidates))
                total += 1
                found += counts[-1] >= task.goals
        area = env.context.navgrid.traversable.sum() * env.context.navgrid.cell_size**2
        print(f"{scene_id}: {area:.1f} m^2 navigable; difficult goals per start (of <= {criterion.candidates} "
              f"tested): {counts}; search {np.mean(times):.2f} s per start")  # fmt: skip
    print(f"starts with at least {task.goals} difficult goals: {found} of {total}")
    env.close()


if __name__ == "__main__":
    main()
