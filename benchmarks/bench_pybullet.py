"""Speed and memory of the PyBullet backend, against raw ``getCameraImage`` as the baseline.

Measures, per scene: house build time (``load`` in a fresh backend, textures cached), the raw
``p.getCameraImage`` frame rate at the camera resolution on the same client and the same poses
(the baseline), ``backend.step`` and ``backend.render`` rates as ratios of it, and the peak
resident memory of the process (``resource.getrusage``). Prints a Markdown table.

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


def bench_scene(*, scene_id: str, frames: int, camera: CameraSpec, renderer: str, seed: int) -> dict[str, float]:
    backend = PyBulletBackend(camera=camera, motion=MotionSpec.mp3d_like(), renderer=renderer)
    t0 = time.perf_counter()
    backend.load(scene_id=scene_id)
    build_s = time.perf_counter() - t0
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

    def raw() -> float:
        t = time.perf_counter()
        for pose in poses:
            c, s = math.cos(pose.heading), math.sin(pose.heading)
            view = p.computeViewMatrix([pose.x, pose.y, camera.height_m], [pose.x + c, pose.y + s, camera.height_m], [0, 0, 1], physicsClientId=cid)
            p.getCameraImage(camera.width, camera.height, view, cam.projection, shadow=0, flags=cam.flags, renderer=cam.renderer, physicsClientId=cid)
        return frames / (time.perf_counter() - t)

    def step() -> float:
        backend.reset(seed=seed)
        t = time.perf_counter()
        for a in actions:
            backend.step(action=a)
        return frames / (time.perf_counter() - t)

    def render() -> float:
        t = time.perf_counter()
        for pose in poses:
            backend.render(pose=pose)
        return frames / (time.perf_counter() - t)

    # interleave repeats so background load affects all three alike; keep the best of each
    best = {"raw": 0.0, "step": 0.0, "render": 0.0}
    for _ in range(3):
        for name, fn in (("raw", raw), ("step", step), ("render", render)):
            best[name] = max(best[name], fn())
    bodies = p.getNumBodies(physicsClientId=cid)
    backend.close()
    return {"build_s": build_s, "bodies": bodies, **best}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["procedural-small/test-000", "procedural-large/test-000"])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--width", type=int, default=84)
    parser.add_argument("--height", type=int, default=84)
    parser.add_argument("--renderer", choices=["tiny", "egl"], default="tiny")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    camera = CameraSpec(width=args.width, height=args.height)
    print(f"| scene | bodies | build (s) | raw getCameraImage (FPS) | step (FPS, x raw) | render (FPS, x raw) |")
    print("|---|---|---|---|---|---|")
    for sid in args.scenes:
        r = bench_scene(scene_id=sid, frames=args.frames, camera=camera, renderer=args.renderer, seed=args.seed)
        print(
            f"| {sid} | {r['bodies']} | {r['build_s']:.2f} | {r['raw']:.0f} | {r['step']:.0f} ({r['step'] / r['raw']:.2f}) "
            f"| {r['render']:.0f} ({r['render'] / r['raw']:.2f}) |"
        )
    print(f"\npeak RSS of this process: {_peak_rss_mb():.0f} MB ({args.width}x{args.height}, renderer {args.renderer})")


if __name__ == "__main__":
    main()
