"""The experiment runner: episodes x methods x seeds fanned out over worker processes.

``run_experiment`` plans one job per (method, scene, seed, episode index), skips the jobs whose
latest attempt in ``episodes.jsonl`` already finished (so re-running a file resumes), and hands the
rest to an executor: a ``process`` pool (``spawn`` start method; one single-threaded
simulator per worker), ``serial`` (in this process, for debugging and tests), or ``ray`` remote
tasks. Each worker keeps one :class:`~core.env.ExplorationEnv` per env configuration across its
episodes (see :mod:`core.episode`). Rows are appended by this process only, one fsync per
episode; an episode that raises is recorded with its error and the run goes on. Episode specs
are derived from (scene, seed, episode index) alone, so every method meets the same start poses.
``train_experiment`` calls each method's trainer per seed and records the checkpoint paths the
runner then hands to the learned policies.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import multiprocessing
import os
import re
import sys
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from core.config import ComponentSpec, Experiment, MethodSpec, resolve
from core.episode import (
    EnvFactory,
    EpisodeJob,
    EpisodeWorker,
    failed_row,
    provenance_of,
    run_job_in_worker,
    set_up_worker,
)
from core.errors import CheckpointError, ConfigError, UnknownComponent
from core.results import (
    CONFIG_FILE,
    EPISODES_FILE,
    FIGURES_DIR,
    EpisodeLog,
    atomic_write_text,
    finished_episodes,
    write_summary,
)
from core.tasks import check_tasks
from core.types import EpisodeSpec

if TYPE_CHECKING:
    from core.plugins import Registry

CHECKPOINTS_FILE = "checkpoints.json"
FIGURES_PER_METHOD = 2
# Keys of config.yaml that may change between a run and its resume: how, not what, is computed.
_RESUMABLE_KEYS = ("executor", "output")
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")


# --------------------------------------------------------------------------- planning


def derive_seed(*parts: object) -> int:
    """A stable 31-bit seed from any parts (``hash()`` is salted per process, blake2b is not)."""
    digest = hashlib.blake2b("\x1f".join(str(p) for p in parts).encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") & 0x7FFFFFFF


def episode_spec(*, scene_id: str, seed: int, episode_index: int) -> EpisodeSpec:
    """The episode every method meets for this (scene, seed, index): its seed fixes the start."""
    return EpisodeSpec(scene_id=scene_id, seed=derive_seed("episode", scene_id, seed, episode_index),
                       episode_index=episode_index)  # fmt: skip


def resolve_scenes(*, experiment: Experiment, registry: Registry, split: str | None = None) -> list[str]:
    """The scene ids an experiment names: its explicit ``ids``, or the first ``count`` scenes of
    ``set`` in ``split`` as the backend lists them."""
    spec = experiment.scenes
    if spec.ids is not None:
        return list(spec.ids)
    backend_spec = experiment.backend
    cls = registry.get("backend", backend_spec.id)
    if "scene_set" in inspect.signature(cls.__init__).parameters and "scene_set" not in backend_spec.options:
        # A backend that lists one scene set at a time (pybullet): list the set the file names.
        backend_spec = ComponentSpec(id=backend_spec.id, options={**backend_spec.options, "scene_set": spec.set})
    backend = EnvFactory(backend=backend_spec, env=experiment.env).build_backend(registry=registry)
    try:
        split = split or spec.split
        listed = backend.scenes(split=split)
    finally:
        backend.close()
    prefix = f"{spec.set}/"
    scenes = [s for s in listed if s.startswith(prefix)]
    if not scenes:
        sets = sorted({s.split("/", 1)[0] for s in listed if "/" in s})
        raise UnknownComponent(
            f"{experiment.source}: scenes.set: backend '{experiment.backend.id}' has no scenes of set "
            f"'{spec.set}' in split '{split}'; its sets there: {', '.join(sets) or 'none'}"
        )
    return scenes[: spec.count] if spec.count is not None else scenes


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def plan_jobs(
    *, experiment: Experiment, scenes: list[str], run_dir: Path, registry: Registry,
    checkpoints: dict[str, dict[str, str]] | None = None,
) -> list[EpisodeJob]:  # fmt: skip
    """Every job of the experiment in a seed-major order (each seed's episodes finish together,
    so a partial run already has complete seeds). The first episodes of each method draw a
    trajectory figure."""
    checkpoints = checkpoints or {}
    attempt = uuid.uuid4().hex[:12]
    plugins = {m.name: _method_provenance(experiment=experiment, method=m, registry=registry)
               for m in experiment.methods}  # fmt: skip
    landmarks = {m.name: needs_landmarks(experiment=experiment, method=m, registry=registry)
                 for m in experiment.methods}  # fmt: skip
    jobs: list[EpisodeJob] = []
    figures_left = {m.name: FIGURES_PER_METHOD for m in experiment.methods}
    for seed in experiment.seeds:
        for scene_id in scenes:
            for index in range(experiment.episodes):
                spec = episode_spec(scene_id=scene_id, seed=seed, episode_index=index)
                for method in experiment.methods:
                    figure = None
                    if figures_left[method.name] > 0:
                        figures_left[method.name] -= 1
                        name = f"trajectory-{_safe_name(method.name)}-{_safe_name(scene_id)}-s{seed}-e{index}.png"
                        figure = str(run_dir / FIGURES_DIR / name)
                    jobs.append(
                        EpisodeJob(
                            method=method,
                            backend=experiment.backend,
                            env=experiment.env,
                            metrics=experiment.metrics,
                            tasks=experiment.tasks,
                            interval_steps=experiment.interval_steps,
                            episode=spec,
                            seed=seed,
                            policy_seed=derive_seed("policy", scene_id, seed, index),
                            checkpoint=_checkpoint_for(method=method, seed=seed, checkpoints=checkpoints),
                            figure_path=figure,
                            attempt=attempt,
                            plugins=plugins[method.name],
                            landmarks=landmarks[method.name],
                        )
                    )
    return jobs


def needs_landmarks(*, experiment: Experiment, method: MethodSpec, registry: Registry) -> bool:
    """Whether any plugin of this method's episodes declares ``needs_landmarks`` (mining landmark
    views costs renders, so the env only does it when asked)."""
    refs = [("policy", method.policy.id)] + ([("reward", method.reward.id)] if method.reward else [])
    refs += [("metric", m.id) for m in experiment.metrics] + [("task", t.id) for t in experiment.tasks]
    return any(bool(getattr(registry.get(kind, id), "needs_landmarks", False)) for kind, id in refs)


def _checkpoint_for(*, method: MethodSpec, seed: int, checkpoints: dict[str, dict[str, str]]) -> str | None:
    if method.checkpoint is not None:
        return str(method.checkpoint)
    if method.trainer is None:
        return None
    trained = checkpoints.get(method.name, {}).get(str(seed))
    if trained is None:
        raise CheckpointError(
            f"method '{method.name}' names trainer '{method.trainer.id}' but has no checkpoint for seed "
            f"{seed}: run `explore train` on the experiment first, or give methods[].checkpoint"
        )
    return trained


def _method_provenance(*, experiment: Experiment, method: MethodSpec, registry: Registry) -> dict[str, Any]:
    """Plugin ids and the distribution versions that supplied them, recorded in every row."""
    return {
        "backend": provenance_of(registry=registry, kind="backend", id=experiment.backend.id),
        "policy": provenance_of(registry=registry, kind="policy", id=method.policy.id),
        "reward": provenance_of(registry=registry, kind="reward", id=method.reward.id) if method.reward else None,
        "trainer": provenance_of(registry=registry, kind="trainer", id=method.trainer.id) if method.trainer else None,
        "metrics": [provenance_of(registry=registry, kind="metric", id=m.id) for m in experiment.metrics],
        "tasks": [provenance_of(registry=registry, kind="task", id=t.id) for t in experiment.tasks],
        "noise": [provenance_of(registry=registry, kind="noise", id=n.id) for n in experiment.env.noise],
    }


# --------------------------------------------------------------------------- run folder


def _comparable(config: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in config.items() if k not in _RESUMABLE_KEYS}


def prepare_run_dir(*, experiment: Experiment) -> Path:
    """Create the run folder and write ``config.yaml``; refuse to resume into a folder made by a
    different experiment (mixed results would be silently wrong)."""
    run_dir = Path(experiment.output)
    run_dir.mkdir(parents=True, exist_ok=True)
    config = experiment.to_dict()
    path = run_dir / CONFIG_FILE
    if path.exists() and (run_dir / EPISODES_FILE).exists():
        try:
            previous = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError as exc:
            raise ConfigError(f"{path}: unreadable resolved config ({exc}); remove the run folder") from exc
        old, new = _comparable(previous), _comparable(config)
        if old != new:
            changed = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise ConfigError(
                f"{experiment.source}: output: the run folder {run_dir} holds results of a different "
                f"configuration (changed keys: {', '.join(changed)}); resuming would mix them. Set "
                "another 'output' or delete that folder."
            )
    atomic_write_text(path=path, text=yaml.safe_dump(config, sort_keys=False, allow_unicode=True))
    return run_dir


def _read_checkpoints(run_dir: Path) -> dict[str, dict[str, str]]:
    path = run_dir / CHECKPOINTS_FILE
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"{path}: not valid JSON ({exc}); rerun `explore train`") from exc


# --------------------------------------------------------------------------- executors


@contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Child processes inherit these at start: one BLAS/OpenMP thread per simulator process."""
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update({k: "1" for k in THREAD_VARIABLES})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_count(experiment: Experiment, n_jobs: int) -> int:
    wanted = experiment.executor.workers or os.cpu_count() or 1
    return max(1, min(wanted, n_jobs))


def _run_serial(jobs: list[EpisodeJob], registry: Registry, on_done: Callable[[EpisodeJob, list[dict]], None]) -> None:
    # The worker runs torch (if a method loads it) on one thread; give this process its own
    # setting back afterwards. torch is not imported here for that: most runs never need it.
    torch = sys.modules.get("torch")
    threads = torch.get_num_threads() if torch is not None else None
    worker = EpisodeWorker(registry=registry)
    try:
        for job in jobs:
            on_done(job, worker.run(job))
    finally:
        worker.close()
        if threads is not None:
            torch.set_num_threads(threads)


def _mp_context() -> multiprocessing.context.BaseContext:
    # spawn: each worker starts clean with this process's *current* environment (the thread
    # variables above) and sys.path. fork is unsafe with pybullet/torch state, and forkserver
    # children inherit the server's environment from whenever it was first started.
    return multiprocessing.get_context("spawn")


def _run_processes(jobs: list[EpisodeJob], workers: int, on_done: Callable[[EpisodeJob, list[dict]], None]) -> None:
    with (
        _single_threaded_children(),
        ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=set_up_worker) as pool,
    ):
        # Keep at most 2 jobs per worker in flight so a crash loses little and results stream in.
        pending: dict[Future, EpisodeJob] = {}
        queue = list(jobs)
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                job = queue.pop(0)
                pending[pool.submit(run_job_in_worker, job)] = job
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                job = pending.pop(future)
                try:
                    rows = future.result()
                except Exception as exc:  # the worker process itself died (segfault, OOM kill)
                    rows = [failed_row(job=job, error=f"worker process failed: {type(exc).__name__}: {exc}",
                                       wall_time_s=0.0)]  # fmt: skip
                on_done(job, rows)


def _run_ray(jobs: list[EpisodeJob], workers: int, on_done: Callable[[EpisodeJob, list[dict]], None]) -> None:
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(
            "executor.type: 'ray' needs the ray package, which is not installed: "
            "pip install 'explore-bench[ray]' (or use executor type 'process')"
        ) from exc
    if not ray.is_initialized():
        # RAY_ADDRESS (if set) joins an existing cluster; otherwise a local one with `workers` CPUs.
        ray.init(num_cpus=None if os.environ.get("RAY_ADDRESS") else workers,
                 runtime_env={"env_vars": {k: "1" for k in THREAD_VARIABLES}})  # fmt: skip
    remote = ray.remote(num_cpus=1)(run_job_in_worker)
    pending = {remote.remote(job): job for job in jobs}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(done[0])
        try:
            rows = ray.get(done[0])
        except Exception as exc:  # a ray task that died without returning rows
            rows = [failed_row(job=job, error=f"ray task failed: {type(exc).__name__}: {exc}", wall_time_s=0.0)]
        on_done(job, rows)


def _progress(enabled: bool) -> Any:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        TextColumn("{task.fields[status]}"), disable=not enabled, transient=False,
    )  # fmt: skip


# --------------------------------------------------------------------------- entry points


def run_experiment(experiment: Experiment, *, registry: Registry | None = None, progress: bool = True) -> Path:
    """Evaluate every method of ``experiment``; resume a partial run; return the run folder."""
    from core.plugins import get_registry

    custom_registry = registry is not None and registry is not get_registry()
    registry = registry if registry is not None else get_registry()
    resolve(experiment, registry)
    if custom_registry and experiment.executor.type != "serial":
        # Worker processes rebuild the registry from the installed entry points; an in-memory
        # registry (tests, notebooks) cannot cross a process boundary.
        raise ConfigError(
            f"{experiment.source}: executor.type: a registry passed to run_experiment() is only used "
            f"with executor type 'serial', got '{experiment.executor.type}'"
        )
    # A task that cannot be built (a missing model checkpoint) fails now, not in every episode.
    check_tasks(specs=experiment.tasks, registry=registry, where=f"{experiment.source}: ")
    run_dir = prepare_run_dir(experiment=experiment)
    scenes = resolve_scenes(experiment=experiment, registry=registry)
    jobs = plan_jobs(experiment=experiment, scenes=scenes, run_dir=run_dir, registry=registry,
                     checkpoints=_read_checkpoints(run_dir))  # fmt: skip

    log = EpisodeLog(path=run_dir / EPISODES_FILE)
    previous = log.read()
    log.repair()
    done = finished_episodes(previous)
    todo = [j for j in jobs if j.key not in done]
    failures = 0

    with _progress(progress) as bar:
        task = bar.add_task(
            experiment.name,
            total=len(jobs),
            completed=len(jobs) - len(todo),
            status=f"resumed, {len(jobs) - len(todo)} done" if len(todo) < len(jobs) else "",
        )

        def on_done(job: EpisodeJob, rows: list[dict]) -> None:
            nonlocal failures
            log.append(rows=rows)
            failed = any(r.get("error") for r in rows)
            failures += failed
            bar.update(task, advance=1, status=f"{job.method.name} {job.episode.scene_id}"
                       + (f" [red]{failures} failed" if failures else ""))  # fmt: skip

        if todo:
            kind = experiment.executor.type
            if kind == "serial":
                _run_serial(todo, registry, on_done)
            elif kind == "ray":
                _run_ray(todo, _worker_count(experiment, len(todo)), on_done)
            else:
                _run_processes(todo, _worker_count(experiment, len(todo)), on_done)

    markdown = write_summary(run_dir=run_dir, rows=log.read(), method_order=[m.name for m in experiment.methods])
    if progress:
        print(markdown)
    return run_dir


def train_experiment(
    experiment: Experiment, *, registry: Registry | None = None, progress: bool = True
) -> dict[str, dict[int, Path]]:
    """Train every method that names a trainer, once per seed, on the ``train`` split of the
    experiment's scene set (explicit scene ids are used as given). Checkpoints live in
    ``RUN_DIR/checkpoints/<method>/seed-<seed>/``; their paths are recorded in
    ``RUN_DIR/checkpoints.json``, where ``run_experiment`` finds them. Trainers resume."""
    from core.plugins import get_registry

    registry = registry if registry is not None else get_registry()
    resolve(experiment, registry)
    run_dir = prepare_run_dir(experiment=experiment)
    methods = [m for m in experiment.methods if m.trainer is not None]
    if not methods:
        raise ConfigError(f"{experiment.source}: methods: no method names a 'trainer'; nothing to train")
    split = None if experiment.scenes.ids is not None else "train"
    scenes = resolve_scenes(experiment=experiment, registry=registry, split=split)
    trained: dict[str, dict[int, Path]] = {}
    record = _read_checkpoints(run_dir)
    with _progress(progress) as bar:
        task = bar.add_task(f"train {experiment.name}", total=len(methods) * len(experiment.seeds), status="")
        for method in methods:
            # Mine landmark views only if what trains needs them (a landmarks oracle as expert).
            refs = [("policy", method.policy.id), ("trainer", method.trainer.id)]
            refs += [("reward", method.reward.id)] if method.reward else []
            landmarks = any(bool(getattr(registry.get(k, i), "needs_landmarks", False)) for k, i in refs)
            for seed in experiment.seeds:
                bar.update(task, status=f"{method.name} seed {seed}")
                where = f"{experiment.source}: methods[{experiment.methods.index(method)}]"
                trainer = registry.instantiate("trainer", method.trainer.id, dict(method.trainer.options),
                                               f"{where}.trainer.options")  # fmt: skip
                reward = None
                if method.reward is not None:
                    reward = registry.instantiate("reward", method.reward.id, dict(method.reward.options),
                                                  f"{where}.reward.options")  # fmt: skip
                make_env = EnvFactory(backend=experiment.backend, env=experiment.env, reward=method.reward,
                                      scenes=tuple(scenes), seed=seed, landmarks=landmarks,
                                      registry=registry)  # fmt: skip
                output_dir = run_dir / "checkpoints" / _safe_name(method.name) / f"seed-{seed}"
                checkpoint = Path(trainer.train(make_env=make_env, policy_options=dict(method.policy.options),
                                                reward=reward, output_dir=output_dir, seed=seed))  # fmt: skip
                trained.setdefault(method.name, {})[seed] = checkpoint
                record.setdefault(method.name, {})[str(seed)] = str(checkpoint)
                # Written after every seed so an interrupted training keeps what finished.
                atomic_write_text(path=run_dir / CHECKPOINTS_FILE, text=json.dumps(record, indent=2, sort_keys=True))
                bar.update(task, advance=1)
    return trained


__all__ = [
    "EnvFactory",
    "EpisodeJob",
    "derive_seed",
    "episode_spec",
    "plan_jobs",
    "resolve_scenes",
    "run_experiment",
    "train_experiment",
]
