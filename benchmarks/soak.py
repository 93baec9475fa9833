"""Soak: many short episodes through the real runner, watching each worker's memory.

Runs ``--episodes`` (default 2,000) episodes of ``--steps`` (default 20) steps of random-actions
on procedural-small houses with the ``process`` executor and ``--workers`` (default 2) workers,
and samples every worker process's peak resident set (``VmHWM``) and current RSS from /proc while
it runs. Reports, per worker, the peak RSS after its first episode, after the warm-up
(``--warmup`` of the run, default 10 %: every house built once, the backend's scene cache full),
and at the end; the growth from warm-up to end (target < 10 %), and episodes/s (wall).

Usage: ``python benchmarks/soak.py [--episodes 2000] [--workers 2] [--write docs/benchmarks.md]``
(``--write`` replaces the "Soak" section of that file).
"""

from __future__ import annotations

import _thread
import argparse
import os
import platform
import re
import tempfile
import threading
import time
from pathlib import Path

import yaml


def _children(parent: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        # pid (comm) state ppid ...: comm may hold spaces, so split after its closing bracket
        if int(stat.rsplit(")", 1)[1].split()[1]) != parent:
            continue
        try:  # episode workers only (not multiprocessing's resource tracker)
            if b"spawn_main" in Path(f"/proc/{entry}/cmdline").read_bytes():
                out.append(int(entry))
        except OSError:
            continue
    return out


def _memory_mb(pid: int) -> tuple[float, float] | None:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
    try:
        return int(fields["VmHWM"].split()[0]) / 1024.0, int(fields["VmRSS"].split()[0]) / 1024.0
    except (KeyError, ValueError):
        return None


class Sampler(threading.Thread):
    """Every ``period`` s: (episodes finished, {pid: (peak MB, rss MB)}) of this process's children."""

    def __init__(self, episodes_file: Path, period: float = 0.5) -> None:
        super().__init__(daemon=True)
        self.episodes_file, self.period = episodes_file, period
        self.samples: list[tuple[int, dict[int, tuple[float, float]]]] = []
        self.stop = threading.Event()

    def _finished(self) -> int:
        try:
            with open(self.episodes_file, "rb") as handle:
                return sum(1 for _ in handle)
        except OSError:
            return 0

    def run(self) -> None:
        me = os.getpid()
        while not self.stop.is_set():
            mem = {pid: m for pid in _children(me) if (m := _memory_mb(pid)) is not None}
            if mem:
                self.samples.append((self._finished(), mem))
            self.stop.wait(self.period)


def experiment(folder: Path, *, episodes: int, steps: int, workers: int, scenes: int) -> Path:
    per_scene_seed = 10
    seeds = list(range(max(1, -(-episodes // (scenes * per_scene_seed)))))
    config = {
        "name": "soak",
        "backend": {"id": "pybullet", "options": {"scene_set": "procedural-small"}},
        "scenes": {"set": "procedural-small", "split": "test", "count": scenes},
        "env": {"profile": "avd-like", "max_steps": steps},
        "methods": [{"name": "random-actions", "policy": "random-actions"}],
        "metrics": ["area-visited"],
        "seeds": seeds,
        "episodes": per_scene_seed,
        "interval_steps": [steps],
        "output": str(folder / "run"),
        "executor": {"type": "process", "workers": workers},
    }
    path = folder / "soak.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenes", type=int, default=10, help="procedural-small test houses cycled")
    ap.add_argument("--warmup", type=float, default=0.1, help="fraction of the run before the 'start' figure")
    ap.add_argument("--minutes", type=float, default=None,
                    help="stop after this long (Ctrl-C to the runner) and report the episodes done")  # fmt: skip
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()

    from core.config import load_experiment
    from core.results import EpisodeLog
    from core.runner import run_experiment

    folder = Path(tempfile.mkdtemp(prefix="soak-"))
    path = experiment(folder, episodes=args.episodes, steps=args.steps, workers=args.workers, scenes=args.scenes)
    exp = load_experiment(path)
    total = len(exp.seeds) * args.scenes * exp.episodes
    sampler = Sampler(folder / "run" / "episodes.jsonl")
    load_start = os.getloadavg()[0]
    sampler.start()
    t0 = time.perf_counter()
    if args.minutes is not None:
        timer = threading.Timer(60.0 * args.minutes, _thread.interrupt_main)
        timer.daemon = True
        timer.start()
    stopped = False
    try:
        run_experiment(exp, progress=False)
    except KeyboardInterrupt:
        stopped = True
    wall = time.perf_counter() - t0
    sampler.stop.set()
    sampler.join()
    load_end = os.getloadavg()[0]
    rows = EpisodeLog(path=folder / "run" / "episodes.jsonl").read()
    failed = sum(1 for r in rows if r.get("error"))
    planned, total = total, len(rows)

    pids = sorted({pid for _, mem in sampler.samples for pid in mem})
    warm = int(args.warmup * total)
    table = []
    for pid in pids:
        seen = [(n, mem[pid]) for n, mem in sampler.samples if pid in mem]
        first = next((m for n, m in seen if n >= 1), seen[0][1])
        start = next((m for n, m in seen if n >= warm), seen[-1][1])
        end = seen[-1][1]
        table.append((pid, first[0], start[0], end[0], 100.0 * (end[0] / start[0] - 1.0), end[1]))
    lines = [
        f"`python benchmarks/soak.py --episodes {args.episodes} --steps {args.steps} --workers {args.workers} "
        f"--scenes {args.scenes}`: {total} episodes of {args.steps} steps of random-actions on {args.scenes} "
        f"procedural-small test houses, `process` executor with {args.workers} workers, avd-like profile, "
        f"area-visited. {platform.machine()}, {os.cpu_count()} CPUs shared with other jobs (1-min load average "
        f"{load_start:.1f} at the start, {load_end:.1f} at the end).",
        "",
        *(
            [f"- Stopped by `--minutes {args.minutes:g}` after {total} of the {planned} planned episodes.", ""]
            if stopped
            else []
        ),  # fmt: skip
        f"- {total} episodes in {wall:.0f} s wall: **{total / wall:.2f} episodes/s** "
        f"({total * args.steps / wall:.0f} env steps/s incl. resets, start-up and result writing); {failed} failed.",
        "",
        f"| worker pid | peak RSS after its 1st episode (MB) | after {100 * args.warmup:.0f} % of the run (MB) | "
        "at the end (MB) | growth warm-up -> end | RSS at the end (MB) |",
        "|---|---:|---:|---:|---:|---:|",
        *[f"| {pid} | {a:.0f} | {b:.0f} | {c:.0f} | {g:+.1f} % | {r:.0f} |" for pid, a, b, c, g, r in table],
    ]
    body = "\n".join(lines)
    print(body)
    if args.write:
        text = args.write.read_text() if args.write.exists() else "# Benchmarks\n"
        section = "## Soak\n\n" + body.strip() + "\n"
        pattern = re.compile(r"^## Soak\n.*?(?=^## |\Z)", re.S | re.M)
        text = pattern.sub(lambda _: section + "\n", text) if pattern.search(text) else text.rstrip() + "\n\n" + section
        args.write.write_text(text)


if __name__ == "__main__":
    main()
