"""The pose predictor P learns: trained on the synthetic room's pose pairs with the depth channel
(``pose_depth``), its loss on pairs it never saw beats the loss of the best constant prediction
(the held-out labels' own means and sign rate), the level at which the RGB-only P of the
benchmark stayed (docs/benchmarks.md, "Downstream tasks: view localization")."""

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from core.testing.room_backend import SyntheticRoomBackend
from core.types import CameraSpec, MotionSpec
from explore_plugins.tasks.view_localization.models import PosePredictor, ViewLocalizationConfig, views_to_tensor
from explore_plugins.tasks.view_localization.pairs import PairSamplingConfig, sample_pairs

CAMERA = CameraSpec(width=32, height=32)
PX = 16
pytestmark = pytest.mark.slow  # samples pairs and trains P for 300 small steps (about 3 s on an idle core)


@pytest.fixture
def one_thread():
    """One torch thread, as the trainers use (several on a busy machine cost many times the CPU)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _pairs(seed: int, anchors: int):
    backend = SyntheticRoomBackend(camera=CAMERA, motion=MotionSpec.avd_like())
    backend.load(scene_id="synthetic/room-000")
    pairs = sample_pairs(backend=backend, navgrid=backend.navigability(), anchors=anchors,
                         config=PairSamplingConfig(), rng=np.random.default_rng(seed))  # fmt: skip
    views = views_to_tensor(pairs.rgb, pairs.depth, image_px=PX)
    return views[pairs.pair_i], views[pairs.pair_j], torch.from_numpy(pairs.labels).float()


def test_p_with_depth_beats_the_constant_prediction_on_held_out_pairs(one_thread):
    torch.manual_seed(0)
    x_i, x_j, labels = _pairs(0, 200)
    test_i, test_j, test_labels = _pairs(12345, 100)
    assert len(labels) >= 60 and len(test_labels) >= 30
    pose = PosePredictor(ViewLocalizationConfig(image_px=PX, feature_dim=32, hidden_dim=32, pose_depth=True))
    opt = torch.optim.Adam(pose.parameters(), lr=1e-3, weight_decay=1e-5)
    g = torch.Generator().manual_seed(0)
    for _ in range(300):
        rows = torch.randint(len(labels), (32,), generator=g)
        loss, _ = pose.loss(pose(x_i[rows], x_j[rows]), labels[rows])
        opt.zero_grad()
        loss.backward()
        opt.step()
    pose.eval()
    with torch.no_grad():
        learned, logs = pose.loss(pose(test_i, test_j), test_labels)
    # the best constant on the held-out pairs themselves: their label means and positive-sign rate
    sign = (test_labels[:, 2] > 0).float()
    rate = sign.mean().clamp(1e-3, 1 - 1e-3)
    d_constant = float(((test_labels[:, :2] - test_labels[:, :2].mean(0)) ** 2).mean(0).sum())
    constant = d_constant + float(test_labels[:, 2].abs().var(unbiased=False))
    constant += float(F.binary_cross_entropy(rate.expand_as(sign), sign))
    assert float(learned) < constant, (logs, constant)
    # distance is where depth helps most: d_i is the centre depth of view i
    assert logs["loss_distance"] < 0.5 * d_constant, (logs, d_constant)
