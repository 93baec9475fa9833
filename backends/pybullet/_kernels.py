"""Compiled (numba) conversion of PyBullet's camera buffers into an observation, in one pass.

It runs right after the renderer on every step. TinyRenderer is scalar code, and the CPU's
wide vector units are cold when it returns: the first SIMD numpy/OpenCV calls then run several
times slower than warm (measured in docs/benchmarks.md, "Environment"). This scalar pass
replaces seven such calls (RGBA->RGB, the three-step depth linearisation, the range test, the
instance lookup) with one, with the same float32 arithmetic, so the output is bit-identical.
"""

from __future__ import annotations

import numpy as np

from core._mapkernels import compiled


@compiled
def convert_buffers(rgba, zbuf, seg, neg_b, far, a, max_depth, min_depth, lut, semantic):
    """(rgb HxWx3 uint8, depth HxW float32 metres, instance ids HxW int32 or an empty array).

    ``depth = a / (zbuf * neg_b + far)`` in float32 (a = far*near, neg_b = -(far-near)),
    0 where it exceeds ``max_depth`` or is below ``min_depth``; instance ids are
    ``lut[clip(seg + 1, 0, len(lut) - 1)]`` (seg is the body id, -1 for no hit).
    """
    h, w = zbuf.shape
    rgb = np.empty((h, w, 3), np.uint8)
    depth = np.empty((h, w), np.float32)
    ids = np.empty((h, w) if semantic else (0, 0), np.int32)
    top = lut.shape[0] - 1
    for r in range(h):
        for c in range(w):
            rgb[r, c, 0] = rgba[r, c, 0]
            rgb[r, c, 1] = rgba[r, c, 1]
            rgb[r, c, 2] = rgba[r, c, 2]
            v = a / (zbuf[r, c] * neg_b + far)
            if v > max_depth or v < min_depth:
                v = np.float32(0.0)
            depth[r, c] = v
            if semantic:
                k = seg[r, c] + 1
                if k < 0:
                    k = 0
                elif k > top:
                    k = top
                ids[r, c] = lut[k]
    return rgb, depth, ids
