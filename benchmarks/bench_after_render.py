"""Why the env's per-step work is compiled: the cost of array code right after the renderer.

TinyRenderer is scalar C++; when ``getCameraImage`` returns, the first SIMD-using numpy/OpenCV
calls run several times slower than the same calls warm (figures in docs/benchmarks.md,
"Environment"). The same happens after a few ms of plain Python, so it is not the renderer
evicting our data from the caches; it looks like the CPU's wide vector units waking up.
Scalar compiled code (numba) pays much less.

Measures the median wall time of each probe, three ways: warm (run twice, the second timed),
right after an 84x84 render, and right after 3 ms of pure-Python work. Probes: one numpy
multiply, one ``cv2.warpAffine`` crop, the camera-buffer conversion as seven numpy/OpenCV calls
and as the compiled pass the backend uses (``backends/pybullet/_kernels.py``).

Usage: ``python benchmarks/bench_after_render.py [--trials 400]``.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--scene", default="procedural-small/test-003")
    args = ap.parse_args()

    import pybullet as p

    from backends.pybullet._kernels import convert_buffers
    from backends.pybullet.backend import PyBulletBackend
    from core.types import CameraSpec, MotionSpec

    cv2.setNumThreads(1)
    backend = PyBulletBackend(camera=CameraSpec(), motion=MotionSpec.mp3d_like(), scene_set=args.scene.split("/")[0])
    backend.load(scene_id=args.scene)
    backend.reset(seed=0)
    cam = backend._camera
    pose = backend.true_pose()
    z = backend.navigability().floor_z + cam.spec.height_m

    def render(k: int = 0):
        return p.getCameraImage(
            84,
            84,
            viewMatrix=cam.view_matrix(pose.x, pose.y, pose.heading + 0.01 * k, z),
            projectionMatrix=cam.projection,
            shadow=0,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=cam.client_id,
        )

    _, _, rgba, zbuf, seg = render()
    far, near, lut = cam.far, cam.near, cam.lut
    frame = zbuf.astype(np.float32)
    grid = np.zeros((800, 800), np.uint8)
    m = np.array([[0.45, -0.1, 380.0], [0.1, 0.45, 390.0]])

    def numpy_conversion():
        rgb = cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)
        depth = np.multiply(zbuf, -(far - near), dtype=np.float32)
        depth += far
        np.divide(far * near, depth, out=depth)
        cv2.threshold(depth, 10.0, 0.0, cv2.THRESH_TOZERO_INV, dst=depth)
        return rgb, depth, lut.take(seg + 1, mode="clip")

    probes = {
        "one numpy multiply (84x84 float32)": lambda: frame * np.float32(2.0),
        "one cv2.warpAffine crop (84x84 from 800x800)": lambda: cv2.warpAffine(
            grid, m, (84, 84), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
        ),
        "buffer conversion, 7 numpy/OpenCV calls": numpy_conversion,
        "buffer conversion, one compiled pass": lambda: convert_buffers(rgba, zbuf, seg, *cam._convert_args),
    }

    def spin():
        t0 = time.perf_counter()
        x = 0
        while time.perf_counter() - t0 < 0.003:
            x += 1
        return x

    rows = []
    for name, probe in probes.items():
        probe()
        warm, after_render, after_python = [], [], []
        for k in range(args.trials):
            probe()
            t0 = time.perf_counter()
            probe()
            warm.append(time.perf_counter() - t0)
            render(k)
            t0 = time.perf_counter()
            probe()
            after_render.append(time.perf_counter() - t0)
            spin()
            t0 = time.perf_counter()
            probe()
            after_python.append(time.perf_counter() - t0)
        rows.append((name, *(float(np.median(v)) * 1e6 for v in (warm, after_render, after_python))))
    backend.close()
    width = max(len(r[0]) for r in rows)
    print(f"{'probe (median us)':<{width}}  {'warm':>8}  {'after render':>12}  {'after 3 ms Python':>17}")
    for name, w, r, s in rows:
        print(f"{name:<{width}}  {w:8.1f}  {r:12.1f}  {s:17.1f}")
    print("| probe (median us) | warm | right after an 84x84 render | after 3 ms of Python |\n|---|---|---|---|")
    for name, w, r, s in rows:
        print(f"| {name} | {w:.1f} | {r:.1f} | {s:.1f} |")


if __name__ == "__main__":
    main()
