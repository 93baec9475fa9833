"""area-, smooth-, objects- and landmarks-coverage on hand-built transitions; profile scales."""

import math

import numpy as np
import pytest

from core.errors import ConfigError
from core.testing import make_context
from core.types import Pose, Transition
from explore_plugins.paradigms.coverage import (
    AreaCoverageReward,
    LandmarksCoverageReward,
    ObjectsCoverageReward,
    SmoothCoverageReward,
)

POSE = Pose(1.0, 2.0, 0.0)


def tr(*, before=0.0, after=0.0, counts=(), objects=0, landmarks=0, step=1):
    return Transition(
        step=step,
        action=0,
        collided=False,
        estimated_pose=POSE,
        true_pose=POSE,
        seen_area_before=before,
        seen_area_after=after,
        frame_cell_counts=np.asarray(counts, dtype=np.int64),
        objects_visited=objects,
        landmarks_visited=landmarks,
    )


@pytest.mark.parametrize(("profile", "scale"), [("avd-like", 0.01), ("mp3d-like", 0.001)])
def test_area_coverage_is_scaled_area_gain(profile, scale):
    reward = AreaCoverageReward()
    reward.reset(context=make_context(profile=profile))
    assert reward(transition=tr(before=2.0, after=3.5)) == pytest.approx(1.5 * scale)
    assert reward(transition=tr(before=3.5, after=3.5)) == 0.0


def test_smooth_coverage_is_mean_inverse_sqrt_count():
    reward = SmoothCoverageReward()
    reward.reset(context=make_context(profile="avd-like"))
    expected = 0.3 * (1 / 1 + 1 / 2 + 1 / math.sqrt(2) + 1 / 3) / 4
    assert reward(transition=tr(counts=[1, 4, 2, 9])) == pytest.approx(expected)
    assert reward(transition=tr(counts=[])) == 0.0  # nothing seen (e.g. facing a wall at 0 depth)


def test_scale_option_overrides_profile_and_is_checked():
    reward = SmoothCoverageReward(scale=2.0)
    reward.reset(context=make_context(profile="mp3d-like"))
    assert reward(transition=tr(counts=[4])) == pytest.approx(1.0)
    with pytest.raises(ConfigError, match="smooth-coverage' options.scale"):
        SmoothCoverageReward(scale=-1)


@pytest.mark.parametrize(
    ("cls", "field", "avd", "mp3d"),
    [
        (ObjectsCoverageReward, "objects", 1.0, 0.3),
        (LandmarksCoverageReward, "landmarks", 1.0, 1.0),
    ],
)
def test_visit_coverage_rewards_count_increases_only(cls, field, avd, mp3d):
    for profile, scale in (("avd-like", avd), ("mp3d-like", mp3d)):
        reward = cls()
        reward.reset(context=make_context(profile=profile))
        got = [reward(transition=tr(**{field: n})) for n in (0, 1, 1, 3, 3)]
        assert got == pytest.approx([0.0, scale, 0.0, 2 * scale, 0.0])
        reward.reset(context=make_context(profile=profile))  # a new episode starts from zero again
        assert reward(transition=tr(**{field: 2})) == pytest.approx(2 * scale)
