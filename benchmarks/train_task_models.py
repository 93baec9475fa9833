"""Train the downstream-task models (view localization's R + P, the reconstruction transformer)
directly, as ``explore train experiments/tasks_graph.yaml`` does, with their options on the command
line: graph backend, ``graph:procedural-small`` **train** split, avd-like, one torch thread.

Usage: ``nice -n 10 python benchmarks/train_task_models.py {view-localization,reconstruction}
OUTPUT_DIR [--seed 0] [--opt key=value ...]`` (values parsed as YAML: ``--opt scenes=10``). The
checkpoint folder OUTPUT_DIR is what ``benchmarks/bench_tasks.py --vl-checkpoint/--rec-checkpoint``
reads; training resumes from it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
import yaml

from core.config import ComponentSpec, EnvSpec
from core.episode import EnvFactory
from core.plugins import get_registry

BACKEND = ComponentSpec(id="graph", options={"source_backend": "pybullet", "progress": False})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("trainer", choices=["view-localization", "reconstruction"])
    parser.add_argument("output_dir", type=Path)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--train-scenes", type=int, default=16, help="train scenes the env lists")
    parser.add_argument("--opt", action="append", default=[], help="trainer option key=value (YAML value)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    options = {}
    for item in args.opt:
        key, _, value = item.partition("=")
        options[key] = yaml.safe_load(value)
    registry = get_registry()
    scenes = tuple(f"graph:procedural-small/train-{i:03d}" for i in range(args.train_scenes))
    make_env = EnvFactory(backend=BACKEND, env=EnvSpec(profile="avd-like", max_steps=200), reward=None,
                          scenes=scenes, landmarks=False, registry=registry)  # fmt: skip
    trainer = registry.instantiate("trainer", args.trainer, options, f"trainer '{args.trainer}'")
    started, cpu = time.perf_counter(), time.process_time()
    path = trainer.train(make_env=make_env, policy_options={}, reward=None, output_dir=args.output_dir,
                         seed=args.seed)  # fmt: skip
    print(
        f"{args.trainer} {options}: {path} ({time.perf_counter() - started:.0f} s wall, "
        f"{time.process_time() - cpu:.0f} s CPU)"
    )


if __name__ == "__main__":
    main()
