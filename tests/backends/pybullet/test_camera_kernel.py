"""The compiled buffer conversion against the numpy statement of the same rules, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from backends.pybullet._kernels import convert_buffers


def _reference(rgba, zbuf, seg, *, near, far, max_depth, min_depth, lut):
    rgb = rgba[..., :3].copy()
    depth = np.multiply(zbuf, np.float32(-(far - near)), dtype=np.float32)
    depth += np.float32(far)
    depth = np.float32(far * near) / depth
    depth[depth > np.float32(max_depth)] = 0.0
    depth[depth < np.float32(min_depth)] = 0.0
    ids = lut[np.clip(seg + 1, 0, len(lut) - 1)]
    return rgb, depth, ids


@pytest.mark.parametrize("min_depth", [0.0, 0.4])
def test_convert_buffers_matches_numpy(min_depth):
    rng = np.random.default_rng(3)
    near, far, max_depth = 0.05, 11.0, 10.0
    rgba = rng.integers(0, 256, (84, 84, 4), dtype=np.uint8)
    metres = rng.uniform(0.1, 12.0, (84, 84))  # the depth buffer of these distances
    zbuf = ((far - far * near / metres) / (far - near)).astype(np.float32)
    zbuf[0, :10] = 1.0  # no hit: far plane, beyond max_depth
    zbuf[1, :10] = 0.0  # on the near plane
    seg = rng.integers(-1, 12, (84, 84)).astype(np.int32)
    seg[2, :5] = 40  # a body the lookup table does not know: clipped to its last entry
    lut = rng.integers(0, 9, 8).astype(np.int32)
    f32 = np.float32
    rgb, depth, ids = convert_buffers(
        rgba, zbuf, seg, f32(-(far - near)), f32(far), f32(far * near), f32(max_depth), f32(min_depth), lut, True
    )
    ref = _reference(rgba, zbuf, seg, near=near, far=far, max_depth=max_depth, min_depth=min_depth, lut=lut)
    for got, want in zip((rgb, depth, ids), ref):
        assert got.dtype == want.dtype and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
    assert (depth[0, :10] == 0).all() and (depth > 0).mean() > 0.5
    _, _, none = convert_buffers(
        rgba, zbuf, seg, f32(-(far - near)), f32(far), f32(far * near), f32(max_depth), f32(min_depth), lut, False
    )
    assert none.size == 0
