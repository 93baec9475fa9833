"""Tiny task-model checkpoints for tests and conformance checks: one training step of each
task-model trainer in the synthetic room (core.testing.room_backend), seconds on a CPU."""

from __future__ import annotations

from pathlib import Path

from core.types import CameraSpec

_CAMERA = CameraSpec(width=32, height=32)


def synthetic_room_env(*, rank: int = 0, max_steps: int = 30):
    """An avd-like ExplorationEnv on the synthetic room (a ``make_env`` for trainers)."""
    from core.env import ExplorationEnv
    from core.profiles import get_profile
    from core.testing.room_backend import SyntheticRoomBackend

    backend = SyntheticRoomBackend(camera=_CAMERA, motion=get_profile("avd-like").motion)
    return ExplorationEnv(backend=backend, profile="avd-like", max_steps=max_steps, camera=_CAMERA)


def tiny_task_models(*, root: Path) -> dict[str, str]:
    """``{"view-localization": path, "reconstruction": path}`` trained for one step under ``root``
    (reused when already there)."""
    from explore_plugins.tasks.reconstruction.trainer import ReconstructionTrainer
    from explore_plugins.tasks.view_localization.trainer import ViewLocalizationTrainer

    root = Path(root)
    vl = ViewLocalizationTrainer(scenes=1, anchors_per_scene=60, iterations=1, batch_size=8, image_px=16,
                                 feature_dim=16)  # fmt: skip
    rec = ReconstructionTrainer(scenes=1, views_per_scene=40, episodes_per_scene=1, iterations=1,
                                episodes_per_batch=1, width=8, cut_every=10)  # fmt: skip
    return {
        "view-localization": str(vl.train(make_env=synthetic_room_env, policy_options={}, reward=None,
                                          output_dir=root / "view-localization", seed=0)),
        "reconstruction": str(rec.train(make_env=synthetic_room_env, policy_options={}, reward=None,
                                        output_dir=root / "reconstruction", seed=0)),
    }  # fmt: skip
