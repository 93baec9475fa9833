"""Do the oracles bound every built-in method? The oracle-bound table of docs/benchmarks.md.

Runs the built-in non-oracle methods (random-actions, forward-action, forward-action-plus,
frontier, frontier-plus) and the three oracles on the fixed test episodes of a scene set through
``explore run`` (resumable run folder), then reports per episode whether the best oracle's area
visited is at least each method's, and the best oracle's margin over random-actions.

    python benchmarks/oracle_bound.py --set procedural-small --profile avd-like --steps 200
    python benchmarks/oracle_bound.py --set procedural-large --profile mp3d-like --steps 500

Prints a Markdown table; ``--out`` is the run folder (default /tmp/oracle-bound-<set>).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

METHODS = ("random-actions", "forward-action", "forward-action-plus", "frontier", "frontier-plus")
ORACLES = ("oracle-random", "oracle-landmarks", "oracle-objects")


def write_experiment(
    *, folder: Path, scene_set: str, profile: str, steps: int, count: int, workers: int, episodes: int = 1
) -> Path:
    config = {
        "name": f"oracle-bound-{scene_set}",
        "backend": {"id": "pybullet", "options": {"scene_set": scene_set}},
        "scenes": {"set": scene_set, "split": "test", "count": count},
        "env": {"profile": profile, "max_steps": steps},
        "methods": [{"name": m, "policy": m} for m in METHODS + ORACLES],
        "metrics": ["area-visited"],
        "seeds": [0],
        "episodes": episodes,
        "interval_steps": [steps],
        "output": str(folder / "run"),
        "executor": {"type": "process", "workers": workers},
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "experiment.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def bound_table(rows: list[dict], *, steps: int) -> tuple[str, dict]:
    area: dict[tuple[str, int], dict[str, float]] = defaultdict(dict)
    for r in rows:
        if r.get("error") is None and r.get("step") == steps:
            area[(r["scene_id"], r["episode"])][r["method"]] = float(r["metrics"]["area_visited_m2"])
    episodes = sorted(k for k, v in area.items() if all(m in v for m in METHODS + ORACLES))
    best = {k: max(area[k][o] for o in ORACLES) for k in episodes}
    lines = [
        "| method | mean area m² | best oracle ≥ method (episodes) | share |",
        "|---|---:|---:|---:|",
    ]
    result = {"episodes": len(episodes)}
    for m in METHODS + ORACLES:
        mean = sum(area[k][m] for k in episodes) / max(len(episodes), 1)
        if m in METHODS:
            wins = sum(best[k] >= area[k][m] for k in episodes)
            share = wins / max(len(episodes), 1)
            result[m] = share
            lines.append(f"| {m} | {mean:.2f} | {wins}/{len(episodes)} | {share:.0%} |")
        else:
            tops = sum(area[k][m] == best[k] for k in episodes)
            lines.append(f"| {m} | {mean:.2f} | best on {tops}/{len(episodes)} | |")
    margin = min((best[k] - area[k]["random-actions"] for k in episodes), default=float("nan"))
    lines.append(f"| best oracle | {sum(best.values()) / max(len(best), 1):.2f} | min margin over random-actions: "
                 f"{margin:+.2f} m² | |")  # fmt: skip
    result["min_margin_over_random"] = margin
    return "\n".join(lines) + "\n", result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", default="procedural-small")
    parser.add_argument("--profile", default="avd-like")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=1, help="fixed test episodes per scene")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    from core.config import load_experiment
    from core.results import EpisodeLog
    from core.runner import run_experiment

    folder = args.out or Path(f"/tmp/oracle-bound-{args.set}")
    path = write_experiment(folder=folder, scene_set=args.set, profile=args.profile, steps=args.steps,
                            count=args.count, workers=args.workers, episodes=args.episodes)  # fmt: skip
    started = time.perf_counter()
    run_dir = run_experiment(load_experiment(path), progress=False)
    wall = time.perf_counter() - started
    table, _ = bound_table(EpisodeLog(path=run_dir / "episodes.jsonl").read(), steps=args.steps)
    print(
        f"{args.set}, {args.profile}, T={args.steps}, {args.count} test scenes x {args.episodes} fixed episode(s) ({wall:.0f} s)\n"
    )
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
