"""Speed and memory of the PyBullet backend, against raw ``getCameraImage`` as the baseline.

Measures, per scene: house build time (``load`` in a fresh backend, textures cached), the raw
``p.getCameraImage`` frame rate at the camera resolution on the same client and the same poses
(the baseline), ``backend.step`` and ``backend.render`` rates as ratios of it, and the peak
resident memory of the process (``resource.getrusage``). Rates are per second of this process's
CPU time (PyBullet DIRECT renders in the calling thread, so this is robust on a shared machine),
wall-clock rates in brackets. Prints a Markdown table.

    python benchmarks/bench_pybullet.py --frames 300 --scenes procedural-small/test-000 procedural-large/test-000
"""

from __future__ import annotations

import argparse
import math
import resource
import time

import numpy as np
import pybullet as p

from backends.pybullet.backend import PyBulletBackend
from core.types import CameraSpec, MotionSpec, Pose


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def bench_scene(*, scene_id: str, frames: int, camera: CameraSpec, renderer: str, seed: int, repeats: int = 3) -> dict:
    backend = PyBulletBackend(camera=camera, motion=MotionSpec.mp3d_like(), renderer=renderer)
    t0, c0 = time.perf_counter(), time.process_time()
    backend.load(scene_id=scene_id)
    build_s, build_cpu = time.perf_counter() - t0, time.process_time() - c0
    # one trajectory of random actions, replayed for every measurement
    backend.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.choice(3, size=frames, p=[0.6, 0.2, 0.2]).tolist()
    poses: list[Pose] = []
    for a in actions:
        backend.move(action=a)
        poses.append(backend.true_pose())
    cam = backend._camera  # the same projection, flags and renderer the backend uses
    cid = backend.client_id

    def timed(fn) -> tuple[float, float]:
        t, c = time.perf_counter(), time.process_time()
        fn()
        return frames / max(time.process_time() - c, 1e-9), frames / (time.perf_counter() - t)

    def raw() -> None:
        for pose in poses:
            c, s = math.cos(pose.heading), math.sin(pose.heading)
            view = p.computeViewMatrix(
                [pose.x, pose.y, camera.height_m],
                [pose.x + c, pose.y + s, camera.height_m],
                [0, 0, 1],
                physicsClientId=cid,
            )
            p.getCameraImage(
                camera.width,
                camera.height,
                view,
                cam.projection,
                shadow=0,
                flags=cam.flags,
                renderer=cam.renderer,
                physicsClientId=cid,
            )

    def step() -> None:
        for a in actions:
            backend.step(action=a)

    def render() -> None:
        for pose in poses:
            backend.render(pose=pose)

    # interleave repeats so background load affects all three alike; keep the best of each
    best = {"raw": (0.0, 0.0), "step": (0.0, 0.0), "render": (0.0, 0.0)}
    for _ in range(repeats):
        for name, fn in (("raw", raw), ("step", step), ("render", render)):
            if name == "step":
                backend.reset(seed=seed)
            cpu, wall = timed(fn)
            best[name] = (max(best[name][0], cpu), max(best[name][1], wall))
    bodies = p.getNumBodies(physicsClientId=cid)
    backend.close()
    return {"build_s": build_s, "build_cpu": build_cpu, "bodies": bodies, **best}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["procedural-small/test-000", "procedural-large/test-000"])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--width", type=int, default=84)
    parser.add_argument("--height", type=int, default=84)
    parser.add_argument("--renderer", choices=["tiny", "egl"], default="tiny")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    camera = CameraSpec(width=args.width, height=args.height)
    print(
        "| scene | bodies | build s CPU (wall) | raw getCameraImage FPS (baseline) | step FPS, x raw | render FPS, x raw |"
    )
    print("|---|---|---|---|---|---|")
    for sid in args.scenes:
        r = bench_scene(
            scene_id=sid,
            frames=args.frames,
            camera=camera,
            renderer=args.renderer,
            seed=args.seed,
            repeats=args.repeats,
        )
        raw_cpu, raw_wall = r["raw"]
        cells = [f"{r[k][0]:.0f} ({r[k][1]:.0f}), {r[k][0] / raw_cpu:.2f}x" for k in ("step", "render")]
        print(
            f"| {sid} | {r['bodies']} | {r['build_cpu']:.2f} ({r['build_s']:.2f}) | {raw_cpu:.0f} ({raw_wall:.0f}) | {cells[0]} | {cells[1]} |"
        )
    print(f"\npeak RSS of this process: {_peak_rss_mb():.0f} MB ({args.width}x{args.height}, renderer {args.renderer})")


if __name__ == "__main__":
    main()
