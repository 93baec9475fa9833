"""Planning benchmarks: A* per plan on 400x400 maps, and one frontier episode on PyBullet.

1. A*: ``core.planning.astar`` (the C++ pyastar2d package) against a plain-Python heapq A*
   written here with the same cost model (8-connected, one unit per move, Chebyshev heuristic),
   on the same maps and start/goal pairs; path costs must be equal. scikit-image's
   ``MCP_Geometric`` (Dijkstra with Euclidean move costs, what NavGrid uses) is timed as a second
   reference; its costs differ by design (diagonals cost sqrt 2) so only its time is compared.
2. Frontier: one ``frontier`` episode of T steps on ``procedural-small`` at 84x84 (mp3d-like),
   whole env + policy, single-threaded; the target is under 5 s for T = 500 on one core. Wall
   and CPU (process) time are both printed: on a shared machine CPU time is the steadier one.

Run: ``python benchmarks/bench_planning.py [--pairs 20] [--steps 500] [--skip-episode]``.
Prints one line per measurement and the speed-up ratios against the named baseline.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core: set before numpy loads its BLAS

import argparse
import heapq
import math
import time

import cv2
import numpy as np
from skimage.graph import MCP_Geometric

from core.planning import astar, path_cost

cv2.setNumThreads(1)


def python_astar(traversable: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Reference A*: heapq, 8-connected, unit cost per move, Chebyshev heuristic; returns the cost."""
    h, w = traversable.shape
    best = {start: 0}
    heap = [(max(abs(start[0] - goal[0]), abs(start[1] - goal[1])), 0, start)]
    moves = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
    while heap:
        _, g, (r, c) = heapq.heappop(heap)
        if (r, c) == goal:
            return float(g)
        if g > best.get((r, c), math.inf):
            continue
        for dr, dc in moves:
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w and traversable[rr, cc] and g + 1 < best.get((rr, cc), math.inf):
                best[(rr, cc)] = g + 1
                heapq.heappush(heap, (g + 1 + max(abs(rr - goal[0]), abs(cc - goal[1])), g + 1, (rr, cc)))
    return math.inf


def indoor_like_map(rng: np.random.Generator, size: int = 400) -> np.ndarray:
    """A traversability map with walls on a room grid, doorways and box furniture."""
    free = np.ones((size, size), bool)
    for k in range(0, size, 80):
        free[k : k + 3, :] = False
        free[:, k : k + 3] = False
    for k in range(0, size, 80):  # doorways in every wall segment
        for j in range(40, size, 80):
            free[k : k + 3, j - 8 : j + 8] = True
            free[j - 8 : j + 8, k : k + 3] = True
    for _ in range(60):
        r, c = rng.integers(0, size - 30, size=2)
        hh, ww = rng.integers(5, 25, size=2)
        free[r : r + hh, c : c + ww] = False
    return free


def bench_astar(pairs: int, seed: int = 0) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    maps, queries = [], []
    while len(queries) < pairs:
        free = indoor_like_map(rng)
        cells = np.argwhere(free)
        a, b = cells[rng.integers(len(cells), size=2)]
        maps.append(free)
        queries.append((len(maps) - 1, (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))))
    times = {"pyastar2d": 0.0, "python-heapq": 0.0, "skimage-mcp": 0.0}
    for m, a, b in queries:
        free = maps[m]
        t0 = time.perf_counter()
        path = astar(traversable=free, start=a, goal=b)
        t1 = time.perf_counter()
        ref = python_astar(free, a, b)
        t2 = time.perf_counter()
        mcp = MCP_Geometric(np.where(free, 1.0, np.inf), fully_connected=True)
        mcp.find_costs([a], [b])
        t3 = time.perf_counter()
        ours = path_cost(path) if path is not None else math.inf
        if ours != ref:
            raise SystemExit(f"path cost mismatch on map {m} {a}->{b}: pyastar2d {ours} vs python {ref}")
        times["pyastar2d"] += t1 - t0
        times["python-heapq"] += t2 - t1
        times["skimage-mcp"] += t3 - t2
    return {k: v / pairs * 1000.0 for k, v in times.items()}  # ms per plan


def bench_frontier_episode(steps: int, seed: int = 0) -> dict[str, float]:
    from core.env import ExplorationEnv
    from explore_plugins.baselines.frontier import FrontierPolicy

    env = ExplorationEnv(backend="pybullet", scenes=["procedural-small/test-000"], profile="mp3d-like", max_steps=steps)
    obs, info = env.reset(seed=seed)
    policy = FrontierPolicy()
    policy.reset(context=env.context, seed=seed)
    policy_s = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        t = time.perf_counter()
        action = policy.act(observation=obs, info=info)
        policy_s += time.perf_counter() - t
        obs, _, _, _, info = env.step(action)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return {"episode_s": total, "cpu_s": cpu, "policy_s": policy_s, "area_m2": float(info["gt_seen_area"])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--skip-episode", action="store_true")
    args = parser.parse_args()
    ms = bench_astar(args.pairs)
    print(f"A* on 400x400 indoor-like maps, {args.pairs} start/goal pairs, equal path costs checked")
    for name, value in ms.items():
        print(f"  {name:13s} {value:8.2f} ms/plan   (python-heapq / this = {ms['python-heapq'] / value:6.1f}x)")
    if not args.skip_episode:
        res = bench_frontier_episode(args.steps)
        print(
            f"frontier episode, procedural-small/test-000, 84x84, mp3d-like, T={args.steps}: "
            f"{res['episode_s']:.2f} s wall, {res['cpu_s']:.2f} s CPU ({res['policy_s']:.2f} s wall in the policy), "
            f"{args.steps / res['episode_s']:.0f} steps/s, area seen {res['area_m2']:.1f} m^2; target < 5 s"
        )


if __name__ == "__main__":
    main()
