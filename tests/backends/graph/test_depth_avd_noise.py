"""depth-avd: each effect does what it says, seeded, and the plugin passes the conformance checks."""

import numpy as np
import pytest

from backends.graph.noise import AVDDepthNoise
from core.errors import ConfigError
from core.testing import make_observation

OFF = dict(hole_fraction=0.0, edge_jump_m=0.0, disparity_step=0.0, noise_coef=0.0)


def step_image():
    d = np.full((48, 64), 1.0, np.float32)
    d[:, 32:] = 3.0  # a depth discontinuity down the middle
    d[:4, :4] = 0.0  # no readings
    return d


def test_all_off_is_identity_and_invalid_stays_invalid():
    d = step_image()
    out = AVDDepthNoise(**OFF).perturb(depth=d)
    assert np.array_equal(out, d) and out.dtype == np.float32
    noisy = AVDDepthNoise().perturb(depth=d)
    assert (noisy[:4, :4] == 0).all()


def test_seeded():
    a, b = AVDDepthNoise(), AVDDepthNoise()
    a.reset(seed=3)
    b.reset(seed=3)
    d = step_image()
    assert np.array_equal(a.perturb(depth=d), b.perturb(depth=d))
    b.reset(seed=4)
    a.reset(seed=3)
    assert not np.array_equal(a.perturb(depth=d), b.perturb(depth=d))


def test_blob_holes_cover_the_requested_fraction_in_clumps():
    d = np.full((84, 84), 2.0, np.float32)
    model = AVDDepthNoise(**{**OFF, "hole_fraction": 0.1, "hole_scale_px": 12})
    model.reset(seed=0)
    holes = model.perturb(depth=d) == 0
    assert holes.mean() == pytest.approx(0.1, abs=0.01)
    # Clumped: most hole pixels have a hole neighbour (independent dropout would give ~10%).
    neighbour = np.zeros_like(holes)
    neighbour[1:] |= holes[:-1]
    neighbour[:-1] |= holes[1:]
    assert (neighbour[holes]).mean() > 0.8


def test_edge_noise_only_near_discontinuities():
    d = step_image()
    model = AVDDepthNoise(**{**OFF, "edge_jump_m": 0.5, "edge_drop_prob": 0.5})
    model.reset(seed=1)
    out = model.perturb(depth=d)
    changed = out != d
    cols = np.flatnonzero(changed.any(axis=0))
    assert set(cols.tolist()) <= {3, 4, 31, 32}  # the step and the border of the no-reading corner
    edge = out[4:, 31:33]
    dropped, flying = edge == 0, (edge > 1.0) & (edge < 3.0)
    assert dropped.mean() == pytest.approx(0.5, abs=0.15) and flying.any()


def test_disparity_quantisation_steps_grow_with_distance():
    d = np.linspace(0.5, 6.0, 84 * 84, dtype=np.float32).reshape(84, 84)
    out = AVDDepthNoise(**{**OFF, "disparity_step": 0.01}).perturb(depth=d)
    disp = 1.0 / out
    assert np.allclose(disp / 0.01, np.round(disp / 0.01), atol=1e-3)
    near = np.unique(out[out < 1.0]).size
    far = np.unique(out[out > 5.0]).size
    assert near > far  # fewer distinct levels far away


def test_range_dropout():
    d = np.full((10, 10), 9.0, np.float32)
    assert (AVDDepthNoise(**OFF, max_range=8.0).perturb(depth=d) == 0).all()


def test_apply_copies_observation():
    obs = make_observation(seed=0)
    out = AVDDepthNoise().apply(observation=obs)
    assert out.depth is not obs.depth and out.rgb is obs.rgb and out.delta == obs.delta


@pytest.mark.parametrize(
    "bad", [dict(hole_fraction=1.5), dict(edge_drop_prob=-0.1), dict(max_range=0), dict(noise_coef="x")]
)
def test_bad_options(bad):
    with pytest.raises(ConfigError, match="depth-avd"):
        AVDDepthNoise(**bad)
