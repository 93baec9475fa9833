"""Cost and yield of landmark mining (core/landmarks.py) on PyBullet procedural test scenes.

    python benchmarks/bench_landmarks.py [--scenes 3]

Prints per scene: mining time (renders + embedding + K-means), landmarks kept, their spatial
variance, and how many are reachable from the backend's seeded start pose (the first scene's time includes
loading torch and the embedding).
"""

from __future__ import annotations

import argparse
import time

from core.landmarks import episode_landmarks, mine_landmarks
from core.plugins import get_registry
from core.types import CameraSpec, MotionSpec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--set", default="procedural-small")
    args = parser.parse_args()
    backend = get_registry().instantiate("backend", "pybullet", {}, "bench_landmarks",
                                         injected={"camera": CameraSpec(), "motion": MotionSpec()})  # fmt: skip
    scenes = [s for s in backend.scenes(split="test") if s.startswith(args.set)][: args.scenes]
    for scene in scenes:
        backend.load(scene_id=scene)
        grid = backend.navigability()
        started = time.perf_counter()
        views = mine_landmarks(backend=backend, navgrid=grid, scene_id=scene, seed=0)
        took = time.perf_counter() - started
        backend.reset(seed=0)  # a start pose as an episode would draw it
        reach = episode_landmarks(landmarks=views, navgrid=grid, start=backend.true_pose())
        spreads = [v.spread_m2 for v in views]
        print(f"{scene}: {took:.1f} s, {len(views)} landmarks (variance m^2 min "
              f"{min(spreads, default=float('nan')):.2f} max {max(spreads, default=float('nan')):.2f}), "
              f"{len(reach)} reachable from one start")  # fmt: skip
    backend.close()


if __name__ == "__main__":
    main()
