"""Training curve of a learning run: area seen per training episode vs env steps, from TensorBoard.

Reads the ``episode/gt_seen_area`` scalars (ground-truth seen area, m^2, at each training
episode's end) that the trainers log under ``RUN_DIR/checkpoints/<method>/seed-<s>/tensorboard``,
and plots one smoothed curve per seed (raw points faint), optionally with horizontal reference
lines (e.g. the baselines' mean area on the test scenes).

Usage: ``python benchmarks/learning_curve.py RUN_DIR/checkpoints/ppo-smooth-coverage
--out docs/figures/learning_curve.png [--ref "random-actions (test)=18.5"]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402

TAG = "episode/gt_seen_area"


def read_scalars(*, folder: Path, tag: str = TAG) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of one scalar tag over every event file in ``folder``, sorted by step."""
    accumulator = EventAccumulator(str(folder), size_guidance={"scalars": 0})
    accumulator.Reload()
    if tag not in accumulator.Tags().get("scalars", []):
        return np.zeros(0), np.zeros(0)
    events = accumulator.Scalars(tag)
    steps = np.array([e.step for e in events], dtype=float)
    values = np.array([e.value for e in events], dtype=float)
    order = np.argsort(steps, kind="stable")
    return steps[order], values[order]


def smooth(values: np.ndarray, *, window: int) -> np.ndarray:
    """Trailing moving average (shorter at the start)."""
    cumulative = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(0, idx - window)
    return (cumulative[idx] - cumulative[lo]) / (idx - lo)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("method_dir", type=Path, help="RUN_DIR/checkpoints/<method> (holds seed-*/tensorboard)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--window", type=int, default=5, help="moving average over this many episode waves")
    parser.add_argument("--ref", action="append", default=[], help="LABEL=VALUE horizontal line (m^2)")
    args = parser.parse_args()

    fig, ax = plt.subplots(figsize=(7, 4))
    for seed_dir in sorted(args.method_dir.glob("seed-*")):
        steps, values = read_scalars(folder=seed_dir / "tensorboard")
        if not len(steps):
            continue
        # The envs' episodes all last T steps, so they end in waves: average each wave first.
        waves, inverse = np.unique(steps, return_inverse=True)
        means = np.bincount(inverse, weights=values) / np.bincount(inverse)
        line = ax.plot(
            waves,
            smooth(means, window=args.window),
            label=f"{seed_dir.name} (train episodes, mean of {args.window} waves)",
        )[0]
        ax.scatter(steps, values, s=2, alpha=0.08, color=line.get_color())
        tenth = max(1, len(values) // 10)
        print(f"{seed_dir.name}: {len(values)} episodes, first/last tenth: "
              f"{values[:tenth].mean():.2f} -> {values[-tenth:].mean():.2f} m^2")  # fmt: skip
    for ref in args.ref:
        label, value = ref.rsplit("=", 1)
        ax.axhline(float(value), linestyle="--", linewidth=1, color="gray")
        ax.annotate(label, (0, float(value)), xycoords=("axes fraction", "data"), fontsize=8, va="bottom")
    ax.set_xlabel("env steps (16 envs)")
    ax.set_ylabel("area seen at T=200 (m$^2$, ground truth)")
    ax.set_title(f"PPO smooth-coverage training: {args.method_dir.name}")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)


if __name__ == "__main__":
    main()
