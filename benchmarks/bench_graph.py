"""Benchmark of the graph backend (AVD-style) at 84x84, against the PyBullet backend on the same scene.

Measures, each printed with its baseline:

Steps/s are measured in process CPU time (and wall-clock), since the machine may be shared.

* bare ``GraphBackend.step`` steps/s (random actions, views served from the HDF5 cache);
* ExplorationEnv steps/s on the graph backend — RGB-D + occupancy map + egocentric crops +
  smooth-coverage reward, avd-like profile — (target >= 3,000) and the same env on the PyBullet
  backend on the same source scene: the ratio is the speed-up of pre-rendered views;
* the build time of the scene's cache (rendering every view once), its size on disk;
* memory of one loaded cached scene: resident-set growth after ``load`` (lazy: nothing decoded)
  and after the episode (views decoded into the LRU).

Usage: ``python benchmarks/bench_graph.py [--scene procedural-small/test-000] [--steps 5000]
[--pybullet-steps 300] [--cache-dir DIR] [--write docs/benchmarks.md]``. ``--write`` replaces the
"Graph backend" section of that file. Timings on a shared machine are noisy: rerun before quoting.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import tempfile
import time
import warnings
from pathlib import Path

# One simulator per core is the deployment model: keep numpy/OpenCV single-threaded so CPU time
# is one core's time.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def _rss_mb() -> float:
    """Current resident set size (MB) from /proc (ru_maxrss only gives the peak)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _graph_backend(cache_dir: str):
    from backends.graph.backend import GraphBackend
    from core.types import CameraSpec, MotionSpec

    return GraphBackend(
        camera=CameraSpec(),
        motion=MotionSpec.avd_like(),
        cache_dir=cache_dir,
        source_options={"scene_set": "procedural-small"},
    )


def _actions(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).choice(3, size=n, p=[0.6, 0.2, 0.2])


class _NoStore(dict):
    """A dict that keeps nothing: the graph backend's per-view visited-objects cache, disabled."""

    def __setitem__(self, key, value) -> None:
        pass


def _env_steps_per_s(backend, scene: str, steps: int, profile: str = "avd-like", cached: bool = True, maps=None):
    """Env steps/s (CPU, wall); ``cached`` False turns the per-view caches off (the path before
    them); ``maps`` (a list) receives the final map grid and counts."""
    from core.env import ExplorationEnv
    from core.types import CameraSpec
    from explore_plugins.paradigms.coverage import SmoothCoverageReward

    env = ExplorationEnv(
        backend=backend,
        scenes=[scene],
        profile=profile,
        camera=CameraSpec(),
        max_steps=10**9,
        reward=SmoothCoverageReward(),
    )
    env.reset(seed=0)
    saved = getattr(backend, "_visited_by_view", None)
    if not cached:
        env._view_frames = None
        env._view_crops = None
        if saved is not None:
            backend._visited_by_view = _NoStore()
    acts = _actions(steps + 20, 1)
    try:
        for a in acts[:20]:
            env.step(int(a))
        t0, c0 = time.perf_counter(), time.process_time()
        for a in acts[20:]:
            env.step(int(a))
        out = steps / (time.process_time() - c0), steps / (time.perf_counter() - t0)
    finally:
        if saved is not None:
            backend._visited_by_view = saved
    if maps is not None:
        maps.append((env.map.grid.copy(), env.map.counts.copy()))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scene", default="procedural-small/test-000")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--pybullet-steps", type=int, default=300)
    parser.add_argument("--cache-dir", default=None, help="default: a fresh temporary folder (the build is timed)")
    parser.add_argument(
        "--house",
        default="procedural-large/train-010",
        help="a >= 100 m^2 house whose full build is timed (train-010: 129 m^2, the smallest large one); '' skips",
    )
    parser.add_argument("--rounds", type=int, default=3, help="interleaved cached/uncached env runs")
    parser.add_argument("--write", default=None)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    import cv2

    cv2.setNumThreads(1)
    cache_dir = args.cache_dir or tempfile.mkdtemp(prefix="bench-graph-")
    graph_scene = f"graph:{args.scene}"

    # ---- build (render every view once) -------------------------------------------------
    builder = _graph_backend(cache_dir)
    t0 = time.perf_counter()
    path = builder.build(scene_id=graph_scene)
    build_s = time.perf_counter() - t0
    builder.close()
    size_mb = os.path.getsize(path) / 1e6

    # ---- memory of one loaded scene, then the bare backend step (before the big build, whose
    # freed heap would hide later growth) ----------------------------------------------------
    backend = _graph_backend(cache_dir)
    rss0 = _rss_mb()
    backend.load(scene_id=graph_scene)
    rss_loaded = _rss_mb() - rss0
    g = backend.view_graph
    backend.reset(seed=0)
    acts = _actions(args.steps, 0)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in acts:
        backend.step(action=int(a))
    bare_sps = args.steps / (time.process_time() - c0)
    bare_wall = args.steps / (time.perf_counter() - t0)
    rss_episode = _rss_mb() - rss0
    decoded = backend._cache.decoded_views
    lru_mb = sum(a.nbytes for view in backend._cache._lru.values() for a in view if a is not None) / 1e6

    house = None
    if args.house:
        hb = _graph_backend(cache_dir)
        t0, c0 = time.perf_counter(), time.process_time()
        hb.build(scene_id=f"graph:{args.house}", force=True)
        house_wall, house_cpu = time.perf_counter() - t0, time.process_time() - c0
        hb.load(scene_id=f"graph:{args.house}")
        house = (
            hb.view_graph.num_nodes,
            hb.view_graph.num_views,
            house_wall,
            house_cpu,
            float(hb.navigability().traversable.sum()) * hb.navigability().cell_size ** 2,
        )
        hb.close()

    # ---- the full env on the graph backend, then on PyBullet -----------------------------
    # Per-view caches on and off, interleaved (load changes hit both); same actions, so the
    # maps must come out bit-identical.
    on, off, maps = [], [], []
    for _ in range(args.rounds):
        off.append(_env_steps_per_s(backend, graph_scene, args.steps, cached=False, maps=maps))
        on.append(_env_steps_per_s(backend, graph_scene, args.steps, cached=True, maps=maps))
    identical = all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(maps[::2], maps[1::2]))
    env_graph_sps, env_graph_wall = float(np.median([x[0] for x in on])), float(np.median([x[1] for x in on]))
    env_off_sps = float(np.median([x[0] for x in off]))
    speedups = [a[0] / b[0] for a, b in zip(on, off)]
    from backends.pybullet.backend import PyBulletBackend
    from core.types import CameraSpec, MotionSpec

    pb = PyBulletBackend(camera=CameraSpec(), motion=MotionSpec.avd_like(), scene_set=args.scene.split("/")[0])
    env_pb_sps, env_pb_wall = _env_steps_per_s(pb, args.scene, args.pybullet_steps)

    lines = [
        f"Scene `{graph_scene}` at 84x84, avd-like motion (0.3 m hops, 30 deg turns): "
        f"{g.num_nodes} nodes, {g.num_views} views, {g.edges.shape[0]} edges; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs (shared: timings are under contention; 1-min load average "
        f"{os.getloadavg()[0]:.1f} at the end).",
        "",
        "Steps/s are per second of this process's CPU time (robust to the shared machine), wall-clock in brackets.",
        "",
        "| measurement | value | baseline / note |",
        "|---|---|---|",
        f"| bare `GraphBackend.step` | {bare_sps:,.0f} steps/s ({bare_wall:,.0f} wall) | views from the lzf HDF5 cache + LRU |",
        f"| ExplorationEnv on `graph` (RGB-D + map + crops + smooth-coverage) | {env_graph_sps:,.0f} steps/s "
        f"({env_graph_wall:,.0f} wall) | target >= 8,000 (median of {args.rounds}) |",
        f"| the same without the per-view caches (map windows, map crops, visited objects, landmark tests) | {env_off_sps:,.0f} "
        f"steps/s | cached / uncached {float(np.median(speedups)):.2f}x (per round {', '.join(f'{x:.2f}' for x in speedups)}); "
        f"maps bit-identical: {'yes' if identical else 'NO'} |",
        f"| ExplorationEnv on `pybullet`, same scene and profile | {env_pb_sps:,.0f} steps/s ({env_pb_wall:,.0f} wall) "
        f"| ratio graph/pybullet = {env_graph_sps / env_pb_sps:.1f}x |",
        f"| graph backend's share of one env step | {100 * env_graph_sps / bare_sps:.0f}% | the rest is map update, crops, "
        f"object tracker, reward (core) |",
        f"| cache build (render every view once) | {build_s:.1f} s | {g.num_views / build_s:,.0f} views/s |",
        *(
            [
                f"| full build of `graph:{args.house}` ({house[4]:.0f} m^2 reachable floor, {house[0]} nodes, "
                f"{house[1]} views) | {house[3]:.0f} s CPU, {house[2]:.0f} s wall | target < 120 s on one core |"
            ]
            if house
            else []
        ),
        f"| cache file | {size_mb:.1f} MB | {size_mb * 1e3 / g.num_views:.1f} kB per view (RGB + depth mm + instance ids) |",
        f"| RSS growth after `load` | {rss_loaded:.1f} MB | lazy: 0 views decoded |",
        f"| RSS growth after {args.steps} steps | {rss_episode:.1f} MB | {decoded} views decoded in the LRU, "
        f"holding {lru_mb:.1f} MB (LRU cap 1024 views) |",
    ]
    body = "\n".join(lines)
    print(body)
    backend.close()
    pb.close()
    if args.write:
        _write_section(Path(args.write), body)


def _write_section(path: Path, body: str) -> None:
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    section = "## Graph backend\n\n" + body.strip() + "\n"
    pattern = re.compile(r"^## Graph backend\n.*?(?=^## |\Z)", re.S | re.M)
    text = pattern.sub(lambda _: section + "\n", text) if pattern.search(text) else text.rstrip() + "\n\n" + section
    path.write_text(text)


if __name__ == "__main__":
    main()
