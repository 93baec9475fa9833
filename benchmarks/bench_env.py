"""Benchmark of the exploration environment on a procedural PyBullet house at 84x84.

Measures, each printed as a ratio against a named baseline:

* env steps/s (RGB-D render + occupancy map + egocentric crops + objects tracker + area-coverage
  reward) against **raw ``getCameraImage`` FPS** on the same scene, client and poses (target
  >= 0.85). Env and raw camera run in interleaved blocks so load changes hit both; figures are
  given in CPU time (robust on a shared machine) and wall-clock time;
* the same ratio with the backend's instance masks off (``semantic: false``; the raw call then
  passes ``ER_NO_SEGMENTATION_MASK`` too), since an RGB-D agent does not need them;
* the same ratio on further scenes (``--also``; by default a procedural-large house, whose raw
  render rate is close to the ~200 FPS the issue assumed);
* the cost of the map update and of the two crops per step (CPU ms), warm, and the wall time of
  each part of a step measured inside the env loop, right after the renderer;
* the ratio counting resets: 200-step episodes, each reset moving to another house (the
  backend keeps up to 4 built scenes; the same without that cache, ``scene_cache: 1``);
* two processes (one env each, ``multiprocessing`` spawn) against one (target >= 1.7x);
* peak resident memory of one env process (``VmHWM``, not ``ru_maxrss``, which a spawned
  child inherits from its parent; target < 300 MB) and its private anonymous part
  (``/proc/self/smaps_rollup``).

Usage: ``python benchmarks/bench_env.py [--steps 400] [--scene procedural-small/test-003]
[--write docs/benchmarks.md]``. ``--write`` replaces the "Environment" section of that file.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import platform
import re
import resource
import time
from pathlib import Path

import numpy as np


def _make_env(
    scene: str, semantic: bool = True, scenes: list[str] | None = None, scene_cache: int = 4, max_steps=10**9
):
    # Direct imports (not the plugin registry) so the process does not import torch via other
    # plugins: this measures what one env process itself costs.
    import cv2

    from backends.pybullet.backend import PyBulletBackend
    from core.env import ExplorationEnv
    from core.types import CameraSpec, MotionSpec
    from explore_plugins.paradigms.coverage import AreaCoverageReward

    # The deployment model is one single-threaded simulator per core (the runner's workers do the
    # same): OpenCV's thread pool on 84x84 frames only adds wake-ups and contention.
    cv2.setNumThreads(1)
    backend = PyBulletBackend(
        camera=CameraSpec(), motion=MotionSpec.mp3d_like(), scene_set=scene.split("/")[0], semantic=semantic,
        scene_cache=scene_cache,
    )  # fmt: skip
    return ExplorationEnv(
        backend=backend, scenes=scenes or [scene], profile="mp3d-like", max_steps=max_steps, reward=AreaCoverageReward()
    )


def _raw_capture_fn(backend, *, semantic: bool):
    """Bare ``p.getCameraImage`` (same client, renderer, size, projection, segmentation) at a pose."""
    import pybullet as p

    from backends.pybullet.camera import NEAR

    cam = backend.camera_spec
    cid = backend.client_id
    flags = 0 if semantic else p.ER_NO_SEGMENTATION_MASK
    proj = p.computeProjectionMatrixFOV(
        fov=cam.vfov_deg, aspect=cam.width / cam.height, nearVal=NEAR, farVal=cam.max_depth + 1.0, physicsClientId=cid
    )
    z = backend.navigability().floor_z + cam.height_m

    def capture(pose):
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        view = p.computeViewMatrix([pose.x, pose.y, z], [pose.x + c, pose.y + s, z], [0, 0, 1], physicsClientId=cid)
        p.getCameraImage(
            cam.width,
            cam.height,
            viewMatrix=view,
            projectionMatrix=proj,
            shadow=0,
            flags=flags,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=cid,
        )

    return capture


def _run_env(
    scene: str, steps: int, seed: int = 0, warmup: int = 20, blocks: int = 4, raw: bool = False, semantic: bool = True
) -> dict:
    """Env steps/s (wall, CPU) over ``steps`` random-action steps; with ``raw`` also the raw
    camera's FPS at the same poses and the map's own costs."""
    env = _make_env(scene, semantic=semantic)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.choice(3, size=steps + warmup, p=[0.6, 0.2, 0.2])
    for a in actions[:warmup]:
        env.step(int(a))
    capture = _raw_capture_fn(env.backend, semantic=semantic) if raw else None
    env_t, raw_t, render_t = np.zeros(2), np.zeros(2), np.zeros(2)
    poses = []
    for block in np.array_split(actions[warmup:], blocks):
        w0, c0 = time.perf_counter(), time.process_time()
        block_poses = []
        for a in block:
            *_, info = env.step(int(a))
            block_poses.append(info["true_pose"])
        env_t += (time.perf_counter() - w0, time.process_time() - c0)
        poses += block_poses
        if capture is not None:
            w0, c0 = time.perf_counter(), time.process_time()
            for pose in block_poses:
                capture(pose)
            raw_t += (time.perf_counter() - w0, time.process_time() - c0)
            w0, c0 = time.perf_counter(), time.process_time()
            for pose in block_poses:
                env.backend.render(pose=pose)
            render_t += (time.perf_counter() - w0, time.process_time() - c0)
    out = {"env_wall": steps / env_t[0], "env_cpu": steps / env_t[1]}
    if capture is not None:
        out.update(raw_wall=steps / raw_t[0], raw_cpu=steps / raw_t[1], render_cpu=steps / render_t[1])
        depth = env.backend.render(pose=poses[-1]).depth
        m, prof, cam = env.map, env.map_profile, env.camera
        n = min(200, len(poses))
        c0 = time.process_time()
        for pose in poses[:n]:
            m.update(depth=depth, pose=pose, camera=cam)
        out["update_ms"] = (time.process_time() - c0) / n * 1e3
        c0 = time.process_time()
        for pose in poses[:n]:
            m.egocentric_channels(pose=pose, size_m=prof.s_fine, out_px=84)
            m.egocentric_channels(pose=pose, size_m=prof.s_coarse, out_px=84)
        out["crops_ms"] = (time.process_time() - c0) / n * 1e3
    env.close()
    return out


def _run_with_resets(scenes: list[str], *, episode_steps: int, episodes: int, scene_cache: int, seed: int = 0) -> dict:
    """Env steps/s counting resets: ``episodes`` episodes of ``episode_steps`` random-action steps,
    each on the next of ``scenes`` (so every reset changes the house), against the raw camera at
    the same poses. CPU time; the first pass over the scenes (building them) is not counted."""
    env = _make_env(scenes[0], scenes=scenes, scene_cache=scene_cache, max_steps=episode_steps)
    rng = np.random.default_rng(seed)
    env_cpu = raw_cpu = 0.0
    resets = []
    steps = 0
    for episode in range(len(scenes) + episodes):
        scene = scenes[episode % len(scenes)]
        actions = rng.choice(3, size=episode_steps, p=[0.6, 0.2, 0.2])
        c0 = time.process_time()
        env.reset(seed=seed * 1000 + episode, options={"scene_id": scene})
        reset_s = time.process_time() - c0
        poses = []
        for a in actions:
            *_, info = env.step(int(a))
            poses.append(info["true_pose"])
        total = time.process_time() - c0
        capture = _raw_capture_fn(env.backend, semantic=True)
        c0 = time.process_time()
        for pose in poses:
            capture(pose)
        raw = time.process_time() - c0
        if episode >= len(scenes):  # warm: every scene built once
            env_cpu, raw_cpu, steps = env_cpu + total, raw_cpu + raw, steps + len(poses)
            resets.append(reset_s * 1e3)
    env.close()
    return {"env_cpu": steps / env_cpu, "raw_cpu": steps / raw_cpu, "reset_ms": float(np.median(resets))}


def _resets(args) -> list[tuple[str, str, str]]:
    """Rows: the env/raw ratio counting resets, with the scene cache (default) and without (1)."""
    scenes = [f"procedural-small/test-{i:03d}" for i in range(args.reset_scenes)]
    cached, uncached = [], []
    for k in range(args.repeats):  # interleaved, so load changes hit both
        cached.append(_run_with_resets(scenes, episode_steps=200, episodes=args.reset_episodes, scene_cache=4, seed=k))
        uncached.append(
            _run_with_resets(scenes, episode_steps=200, episodes=args.reset_episodes, scene_cache=1, seed=k)
        )

    def ratio(runs):
        rs = [r["env_cpu"] / r["raw_cpu"] for r in runs]
        return float(np.median(rs)), min(rs), max(rs), float(np.median([r["reset_ms"] for r in runs]))

    (rc, lo_c, hi_c, ms_c), (ru, lo_u, hi_u, ms_u) = ratio(cached), ratio(uncached)
    where = f"200-step episodes cycling over {len(scenes)} procedural-small houses, CPU time, median of {args.repeats}"
    return [
        (f"env / raw camera counting resets, scene cache 4 ({where}, range {lo_c:.3f}-{hi_c:.3f})", f"{rc:.3f}", ">= 0.85"),
        (f"the same without the scene cache (scene_cache: 1; range {lo_u:.3f}-{hi_u:.3f})", f"{ru:.3f}", ""),
        ("reset that changes the house, ms CPU: kept scene / rebuilt scene", f"{ms_c:.1f} / {ms_u:.1f}", ""),
    ]  # fmt: skip


def _anonymous_mb() -> float:
    """This process's private anonymous memory (MB; heap, arrays), from /proc/self/smaps_rollup:
    RSS less the file-backed pages of shared libraries, which processes share."""
    try:
        for line in Path("/proc/self/smaps_rollup").read_text().splitlines():
            if line.startswith("Anonymous:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _in_loop_costs(scene: str, steps: int, seed: int = 0) -> dict:
    """Wall ms per env step of each part, timed inside the env loop (right after the renderer,
    where they run; the warm figures above repeat one part back to back)."""
    import backends.pybullet.camera as camera_mod
    import core.env as env_mod
    import core.occupancy as occupancy_mod

    acc: dict[str, float] = {}
    saved = []

    def wrap(owner, name, key):
        fn = getattr(owner, name)
        saved.append((owner, name, fn))

        def timed(*a, **k):
            t0 = time.perf_counter()
            out = fn(*a, **k)
            acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0
            return out

        setattr(owner, name, timed)

    env = _make_env(scene)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.choice(3, size=steps + 20, p=[0.6, 0.2, 0.2])
    for a in actions[:20]:
        env.step(int(a))
    wrap(camera_mod.p, "getCameraImage", "render")
    wrap(camera_mod.AgentCamera, "capture", "capture")
    wrap(occupancy_mod.OccupancyMap, "update", "map update")
    wrap(occupancy_mod.OccupancyMap, "egocentric_channels", "two crops")
    wrap(env_mod.ExplorationEnv, "_update_visits", "objects tracker")
    try:
        t0 = time.perf_counter()
        for a in actions[20:]:
            env.step(int(a))
        total = time.perf_counter() - t0
    finally:
        for owner, name, fn in reversed(saved):
            setattr(owner, name, fn)
        env.close()
    ms = {k: v / steps * 1e3 for k, v in acc.items()}
    ms["buffer conversion"] = ms.pop("capture") - ms["render"]
    ms["rest (motion, glue, reward)"] = total / steps * 1e3 - sum(ms.values())
    ms["step"] = total / steps * 1e3
    return ms


def _peak_rss_mb() -> float:
    """This process's own peak resident set (MB): ``VmHWM`` from /proc/self/status.

    Not ``ru_maxrss``: Linux carries that across ``execve``, so a spawned child reports at
    least the RSS its parent had when it forked (this benchmark's parent holds the houses of
    the counting-resets runs by then), not what the env process itself used."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _worker(args):
    scene, steps, seed = args
    sps = _run_env(scene, steps, seed=seed)["env_wall"]
    return sps, _peak_rss_mb(), _anonymous_mb()


def _parallel(scene: str, steps: int, n: int) -> tuple[float, list[float]]:
    """Aggregate steps/s of ``n`` spawned processes, each running its own env, and their peak RSS."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(n) as pool:
        results = pool.map(_worker, [(scene, steps, 100 + i) for i in range(n)])
    return sum(r[0] for r in results), [(r[1], r[2]) for r in results]


def _scaling(scene: str, steps: int, rounds: int) -> tuple[float, float, float, list[float]]:
    """Alternate one- and two-process runs ``rounds`` times; medians of each and of the ratios."""
    ones, twos, ratios, mems = [], [], [], []
    for _ in range(rounds):
        one, m1 = _parallel(scene, steps, 1)
        two, m2 = _parallel(scene, steps, 2)
        ones.append(one)
        twos.append(two)
        ratios.append(two / one)
        mems += m1 + m2
    return float(np.median(ones)), float(np.median(twos)), float(np.median(ratios)), mems


def _write_section(path: Path, body: str) -> None:
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    section = "## Environment\n\n" + body.strip() + "\n"
    pattern = re.compile(r"^## Environment\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text).rstrip() + "\n"
    else:
        text = text.rstrip() + "\n\n" + section
    path.write_text(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--scene", default="procedural-small/test-003")
    ap.add_argument("--repeats", type=int, default=3, help="single-process env/raw runs (median reported)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating 1-/2-process rounds (median reported)")
    ap.add_argument(
        "--also",
        nargs="*",
        default=["procedural-large/test-000"],
        help="further scenes for the env/raw ratio (single-process runs only)",
    )
    ap.add_argument("--reset-scenes", type=int, default=4, help="houses cycled by the counting-resets figure")
    ap.add_argument("--reset-episodes", type=int, default=8, help="warm 200-step episodes per counting-resets run")
    ap.add_argument("--resets-only", action="store_true", help="print only the counting-resets rows")
    ap.add_argument("--write", type=Path, default=None, help="markdown file whose 'Environment' section to replace")
    args = ap.parse_args()
    if args.resets_only:
        steady = [_run_env(args.scene, args.steps, raw=True, seed=k) for k in range(args.repeats)]
        ratio = float(np.median([run["env_cpu"] / run["raw_cpu"] for run in steady]))
        print(f"env / raw camera, steady state (no resets; {args.scene}, CPU time)  {ratio:.3f}  >= 0.85")
        for name, value, target in _resets(args):
            print(f"{name}  {value}  {target}")
        print(f"1-min load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
        return

    # Repeated single-process runs; each figure is the median over repeats (ratios per repeat).
    runs = [_run_env(args.scene, args.steps, raw=True, seed=k) for k in range(args.repeats)]
    runs_nosem = [_run_env(args.scene, args.steps, raw=True, semantic=False, seed=k) for k in range(args.repeats)]
    r = {key: float(np.median([run[key] for run in runs])) for key in runs[0]}
    ratios = [run["env_cpu"] / run["raw_cpu"] for run in runs]
    r["ratio_cpu"] = float(np.median(ratios))
    r["ratio_wall"] = float(np.median([run["env_wall"] / run["raw_wall"] for run in runs]))
    r["ratio_render"] = float(np.median([run["render_cpu"] / run["raw_cpu"] for run in runs]))
    ratio_nosem = float(np.median([run["env_cpu"] / run["raw_cpu"] for run in runs_nosem]))
    also = {}
    for scene in args.also:
        extra = [_run_env(scene, args.steps, raw=True, seed=k) for k in range(args.repeats)]
        also[scene] = (
            [run["env_cpu"] / run["raw_cpu"] for run in extra],
            float(np.median([run["raw_cpu"] for run in extra])),
        )
    reset_rows = _resets(args)
    costs = [_in_loop_costs(args.scene, args.steps, seed=k) for k in range(args.repeats)]
    cost = {key: float(np.median([c[key] for c in costs])) for key in costs[0]}
    load_start = os.getloadavg()[0]
    one, two, ratio, mems = _scaling(args.scene, args.steps, args.rounds)
    load = os.getloadavg()[0]
    rows = [
        ("env steps/s, CPU time (one process, 84x84, RGB-D + map + reward)", f"{r['env_cpu']:.1f}", ""),
        ("raw getCameraImage FPS, CPU time, same scene and poses (baseline)", f"{r['raw_cpu']:.1f}", ""),
        (
            f"env / raw camera (CPU time; median of {args.repeats}, range {min(ratios):.3f}-{max(ratios):.3f})",
            f"{r['ratio_cpu']:.3f}",
            ">= 0.85",
        ),
        ("env / raw camera (wall clock, interleaved blocks)", f"{r['ratio_wall']:.3f}", ">= 0.85"),
        (
            "backend.render alone / raw camera (CPU): the backend's own buffer conversions",
            f"{r['ratio_render']:.3f}",
            "",
        ),
        (
            "same without instance masks (backend semantic: false, raw call without segmentation), CPU",
            f"{ratio_nosem:.3f}",
            ">= 0.85",
        ),
        *[
            (
                f"env / raw camera on {scene} (raw {raw_fps:.0f} FPS; CPU time, median of {len(rs)}, range "
                f"{min(rs):.3f}-{max(rs):.3f})",
                f"{float(np.median(rs)):.3f}",
                ">= 0.85",
            )
            for scene, (rs, raw_fps) in also.items()
        ],
        *reset_rows,
        ("map update per step, warm: one frame fused repeatedly (ms CPU)", f"{r['update_ms']:.3f}", "well under 1"),
        ("fine + coarse crops per step, warm (ms CPU)", f"{r['crops_ms']:.3f}", ""),
        *[
            (f"in the loop, ms wall per step (median of {args.repeats}): {key}", f"{value:.3f}", "")
            for key, value in cost.items()
        ],
        (f"one spawned process: steps/s (wall, median of {args.rounds})", f"{one:.1f}", ""),
        (f"two spawned processes: aggregate steps/s (wall, median of {args.rounds})", f"{two:.1f}", ""),
        (
            "two / one (wall, median of the per-round ratios)",
            f"{ratio:.2f}x",
            # The 1-min load includes this benchmark's own single-process runs (about 1), so only
            # a shortfall is attributed to other jobs.
            ">= 1.7x"
            + (
                f" (other jobs were running: load {load_start:.1f} on {os.cpu_count()} CPUs)"
                if ratio < 1.7 and (os.cpu_count() or 1) - load_start < 1.5
                else ""
            ),
        ),
        ("peak RSS per env process (MB)", f"{max(m[0] for m in mems):.0f}", "< 300"),
        (
            "of which private anonymous memory (MB; the rest is shared-library pages, shared between processes)",
            f"{max(m[1] for m in mems):.0f}",
            "",
        ),
    ]
    width = max(len(row[0]) for row in rows)
    for name, value, target in rows:
        print(f"{name:<{width}}  {value:>10}  {target}")
    print(
        f"1-min load average: {load_start:.1f} before the multi-process runs, {load:.1f} at the end, "
        f"on {os.cpu_count()} CPUs"
    )
    if args.write:
        table = "\n".join(f"| {n} | {v} | {t} |" for n, v, t in rows)
        body = (
            f"`python benchmarks/bench_env.py --steps {args.steps} --repeats {args.repeats} --rounds {args.rounds} "
            f"--scene {args.scene}`; PyBullet TinyRenderer, "
            f"mp3d-like map, area-coverage reward, random actions (60% forward), no noise. Machine: "
            f"{platform.machine()}, {os.cpu_count()} CPUs shared with other jobs (1-min load average {load_start:.1f} / "
            f"{load:.1f} before / after the multi-process runs), so wall-clock figures are contended; CPU-time ratios are the robust ones.\n\n"
            "| measure | value | target |\n|---|---|---|\n" + table + "\n"
        )
        _write_section(args.write, body)
        print(f"wrote section 'Environment' of {args.write}")


if __name__ == "__main__":
    main()
