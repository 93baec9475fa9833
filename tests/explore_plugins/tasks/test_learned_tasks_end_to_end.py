"""The task-model trainers, tasks and reward end to end on the synthetic room backend: training
runs, resumes bit-identically, and the trained models drive the tasks and the reward."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from core.env import ExplorationEnv
from core.errors import CheckpointError
from core.testing.room_backend import SyntheticRoomBackend
from core.types import CameraSpec, MotionSpec, Pose, Transition
from explore_plugins.tasks.reconstruction.reward import ReconstructionReward
from explore_plugins.tasks.reconstruction.task import ReconstructionTask
from explore_plugins.tasks.reconstruction.trainer import ReconstructionTrainer
from explore_plugins.tasks.view_localization.geometry import relative_pose, relative_pose_from_focus
from explore_plugins.tasks.view_localization.pairs import PairSamplingConfig, sample_pairs
from explore_plugins.tasks.view_localization.task import ViewLocalizationTask
from explore_plugins.tasks.view_localization.trainer import ViewLocalizationTrainer

CAMERA = CameraSpec(width=32, height=32)


def make_env(*, rank: int = 0, max_steps: int = 30) -> ExplorationEnv:
    backend = SyntheticRoomBackend(camera=CAMERA, motion=MotionSpec.avd_like())
    return ExplorationEnv(backend=backend, profile="avd-like", max_steps=max_steps, camera=CAMERA)


pytestmark = pytest.mark.slow  # trains two small models (about 10 s on an idle core)

VL_OPTIONS = dict(scenes=1, anchors_per_scene=100, batch_size=16, image_px=32, feature_dim=32, checkpoint_every=2)
REC_OPTIONS = dict(scenes=1, views_per_scene=40, episodes_per_scene=1, episodes_per_batch=2, width=16,
                   cut_every=10, checkpoint_every=2)  # fmt: skip


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("task-models")
    vl = ViewLocalizationTrainer(iterations=3, **VL_OPTIONS)
    rec = ReconstructionTrainer(iterations=3, **REC_OPTIONS)
    return {
        "vl": vl.train(make_env=make_env, policy_options={}, reward=None, output_dir=root / "vl", seed=0),
        "rec": rec.train(make_env=make_env, policy_options={}, reward=None, output_dir=root / "rec", seed=0),
        "root": root,
    }


def _states(path: Path) -> dict:
    return torch.load(path, weights_only=True)["models"]


@pytest.mark.parametrize("which", ["vl", "rec"])
def test_training_resumes_to_the_same_weights(trained, which):
    cls, options = (ViewLocalizationTrainer, VL_OPTIONS) if which == "vl" else (ReconstructionTrainer, REC_OPTIONS)
    out = trained["root"] / f"{which}-resumed"
    first = cls(iterations=2, **options).train(make_env=make_env, policy_options={}, reward=None, output_dir=out,
                                               seed=0)  # fmt: skip
    assert first.name == "ckpt-000002.pt"
    final = cls(iterations=3, **options).train(make_env=make_env, policy_options={}, reward=None, output_dir=out,
                                               seed=0)  # fmt: skip
    assert final.name == "ckpt-000003.pt"
    assert (out / "tensorboard").is_dir() and any((out / "tensorboard").iterdir())
    straight, resumed = _states(trained[which]), _states(final)
    for net in straight:
        for key, value in straight[net].items():
            torch.testing.assert_close(resumed[net][key], value, rtol=0, atol=0)


def test_pair_labels_give_the_true_relative_pose():
    backend = SyntheticRoomBackend(camera=CAMERA, motion=MotionSpec.avd_like())
    backend.load(scene_id="synthetic/room-000")
    batch = sample_pairs(backend=backend, navgrid=backend.navigability(), anchors=200, config=PairSamplingConfig(),
                         rng=np.random.default_rng(0))  # fmt: skip
    assert len(batch.labels) >= 10 and len(batch.negative_i) >= 10
    d_i, d_j, beta = batch.labels.T
    assert ((d_i >= 1.5) & (d_i <= 3.0) & (d_j >= 1.5) & (d_j <= 3.0)).all()
    assert (np.abs(beta) <= np.pi / 2 + 1e-9).all()


def _episode(env: ExplorationEnv, steps: int, seed: int):
    obs, info = env.reset(seed=seed)
    rgb, est, true, transitions = [obs["rgb"]], [info["estimated_pose"].as_array()], [info["true_pose"].as_array()], []
    depth = [obs["depth"][..., 0]]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, _, _, _, info = env.step(int(rng.choice([0, 0, 1, 2])))
        rgb.append(obs["rgb"])
        depth.append(obs["depth"][..., 0])
        est.append(info["estimated_pose"].as_array())
        true.append(info["true_pose"].as_array())
        transitions.append(env.last_transition)
    record = SimpleNamespace(views=SimpleNamespace(rgb=rgb, depth=depth), estimated_poses=np.stack(est))
    scene = SimpleNamespace(scene_id=env.context.episode.scene_id, profile="avd-like", camera=CAMERA)
    landmarks = tuple(SimpleNamespace(pose=p) for p in (Pose(2.0, 1.0, 1.5), Pose(5.0, 4.0, 3.1)))
    truth = SimpleNamespace(true_poses=np.stack(true), navgrid=env.context.navgrid, landmark_views=landmarks,
                            render=env.backend.render)  # fmt: skip
    return record, scene, truth, transitions


def test_trained_models_drive_both_tasks(trained):
    env = make_env()
    record, scene, truth, _ = _episode(env, 30, seed=1)
    vl = ViewLocalizationTask(checkpoint=str(trained["vl"]), threshold=0.0)
    values = vl.evaluate(record=record, scene=scene, truth=truth)
    assert set(values) == {"view_localization_psr_0.5m", "view_localization_psr_1m", "view_localization_psr_2m"}
    assert all(0.0 <= v <= 1.0 for v in values.values())
    assert (
        values["view_localization_psr_0.5m"] <= values["view_localization_psr_1m"] <= values["view_localization_psr_2m"]
    )
    checked = ViewLocalizationTask(checkpoint=str(trained["vl"]), threshold=0.0, beta_decoding="expected",
                                   depth_check=True).evaluate(record=record, scene=scene, truth=truth)  # fmt: skip
    assert set(checked) == set(values) and all(0.0 <= v <= 1.0 for v in checked.values())
    rec = ReconstructionTask(checkpoint=str(trained["rec"]))
    values = rec.evaluate(record=record, scene=scene, truth=truth)
    assert set(values) == {f"reconstruction_precision_at_{k}" for k in range(1, 6)}
    assert all(0.0 <= v <= 1.0 for v in values.values())
    baseline = ReconstructionTask(checkpoint=str(trained["rec"]), predictor="frequent-concepts")
    assert all(0.0 <= v <= 1.0 for v in baseline.evaluate(record=record, scene=scene, truth=truth).values())
    env.close()


def test_a_missing_or_wrong_checkpoint_is_named(trained, tmp_path):
    with pytest.raises(CheckpointError, match="view-localization checkpoint .*nope.pt does not exist"):
        ViewLocalizationTask(checkpoint=str(tmp_path / "nope.pt"))
    with pytest.raises(CheckpointError, match="is not a reconstruction checkpoint"):
        ReconstructionTask(checkpoint=str(trained["vl"]))


def test_reconstruction_reward_is_zero_when_nothing_new_is_seen(trained):
    env = make_env()
    _, _, _, transitions = _episode(env, 12, seed=2)
    reward = ReconstructionReward(checkpoint=str(trained["rec"]))
    reward.reset(context=env.context)
    rewards = [reward(transition=t) for t in transitions]
    assert all(np.isfinite(rewards)) and any(r != 0.0 for r in rewards)
    # the same view again (same estimated pose, same image): nothing new, exactly 0
    assert reward(transition=transitions[-1]) == 0.0
    # reset forgets: the same episode gives the same rewards
    reward.reset(context=env.context)
    assert [reward(transition=t) for t in transitions] == rewards
    # the rewards telescope: their sum is scale * (uniform loss - final loss)
    assert sum(rewards) == pytest.approx(reward.scale * (reward._uniform_loss - reward.current_loss()), rel=1e-5)
    env.close()


def test_reconstruction_reward_needs_observations(trained):
    env = make_env()
    reward = ReconstructionReward(checkpoint=str(trained["rec"]))
    env.reset(seed=0)
    reward.reset(context=env.context)
    bare = Transition(step=1, action=0, collided=False, estimated_pose=Pose(1, 1, 0), true_pose=Pose(1, 1, 0),
                      seen_area_before=0.0, seen_area_after=0.0, frame_cell_counts=np.zeros(0, int))  # fmt: skip
    with pytest.raises(Exception, match="no observation"):
        reward(transition=bare)
    env.close()


def test_pose_predictor_labels_round_trip_through_the_localizer_frame():
    # the label convention used by training equals the relative pose the localizer composes
    pose_i, pose_j = np.array([0.5, 0.5, 0.3]), np.array([1.7, 2.4, 1.1])
    focus = pose_i[:2] + 2.0 * np.array([np.cos(0.3), np.sin(0.3)])
    d_j = float(np.linalg.norm(focus - pose_j[:2]))
    aim = np.arctan2(*(focus - pose_j[:2])[::-1])
    pose_j[2] = aim  # j looks exactly at the focus
    rel = relative_pose_from_focus(2.0, d_j, pose_j[2] - pose_i[2])
    np.testing.assert_allclose(rel, relative_pose(pose_i, pose_j), atol=1e-9)


class _RoomWithReconstruction:
    """make_env for PPO: the synthetic room env paying the reconstruction reward."""

    def __init__(self, checkpoint: str) -> None:
        self.checkpoint = checkpoint

    def __call__(self, *, rank: int = 0) -> ExplorationEnv:
        env = make_env(rank=rank)
        env.reward_fn = ReconstructionReward(checkpoint=self.checkpoint)
        return env


def test_ppo_trains_with_the_reconstruction_reward(trained, tmp_path):
    from explore_plugins.learning.checkpoint import read_checkpoint
    from explore_plugins.learning.ppo import PPOTrainer

    tiny = {"feature_dim": 16, "fused_dim": 32, "embed_dim": 8, "hidden_dim": 32, "head_dim": 16}
    trainer = PPOTrainer(total_steps=60, num_envs=1, vectorization="sync", rollout_length=20, ppo_epochs=1, num_mini_batch=1,
                         checkpoint_every=3)  # fmt: skip
    path = trainer.train(make_env=_RoomWithReconstruction(str(trained["rec"])), policy_options=tiny, reward=None,
                         output_dir=tmp_path, seed=0)  # fmt: skip
    assert read_checkpoint(path=path)["env_steps"] == 60
    logs = trainer.last_loop.last_logs
    assert np.isfinite(logs["rollout/env_reward"]) and logs["rollout/env_reward"] != 0.0
