"""``depth-avd``: depth noise that looks like the Kinect frames of the Active Vision Dataset.

AVD depth is what makes frontier exploration weak there (paper, section 5): large blob-shaped holes
(dark, shiny or far surfaces), missing or "flying" pixels along depth discontinuities, coarse
steps that grow with distance, and readings that die out at long range. This model adds exactly
those, each with its own option and each switchable off (0): blob holes covering
``hole_fraction`` of the image (a seeded low-resolution random field, upsampled and thresholded at
its quantile), edge noise where neighbouring depths jump by more than ``edge_jump_m`` (dropped with
``edge_drop_prob``, else a random blend of the near and far depth), disparity quantisation
(``1/z`` rounded to steps of ``disparity_step`` 1/m: the depth step at z is about
``disparity_step * z^2``), Gaussian noise with std ``noise_coef * z^2``, and dropout of readings
beyond ``max_range``. Everything is vectorised with numpy/OpenCV; invalid readings are 0.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, ClassVar, Literal

import cv2
import numpy as np

from core.errors import ConfigError
from core.interfaces import NoiseModel
from core.options import Opt
from core.types import Observation


class AVDDepthNoise(NoiseModel):
    """Holes, edge noise, disparity quantisation and range dropout of an AVD-like depth sensor."""

    id = "depth-avd"
    description = "AVD/Kinect-like depth: blob holes, edge dropout/flying pixels, disparity quantisation"
    kind: ClassVar[Literal["depth"]] = "depth"

    def __init__(
        self,
        *,
        hole_fraction: Annotated[float, Opt("fraction of the image in holes", ge=0, le=0.95)] = 0.05,
        hole_scale_px: Annotated[int, Opt("scale of the hole pattern, pixels", ge=1, le=4096)] = 8,
        edge_jump_m: Annotated[float, Opt("depth jump that marks an edge, metres", ge=0, le=100)] = 0.15,
        edge_drop_prob: Annotated[float, Opt("probability an edge pixel is missing", ge=0, le=1)] = 0.5,
        disparity_step: Annotated[float, Opt("disparity quantisation step (1/m)", ge=0, le=1)] = 0.003,
        noise_coef: Annotated[float, Opt("depth noise std per squared metre", ge=0, le=1)] = 0.0015,
        max_range: Annotated[float, Opt("readings beyond this are missing, metres", ge=1e-3, le=1e4)] = 8.0,
    ) -> None:
        checks = {
            "hole_fraction": (hole_fraction, 0.0, 0.95),
            "hole_scale_px": (hole_scale_px, 1, 4096),
            "edge_jump_m": (edge_jump_m, 0.0, 100.0),
            "edge_drop_prob": (edge_drop_prob, 0.0, 1.0),
            "disparity_step": (disparity_step, 0.0, 1.0),
            "noise_coef": (noise_coef, 0.0, 1.0),
            "max_range": (max_range, 1e-3, 1e4),
        }
        for name, (value, lo, hi) in checks.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise ConfigError(f"noise '{self.id}' option {name}: expected a number in [{lo}, {hi}], got {value!r}")
        self.hole_fraction, self.hole_scale_px = float(hole_fraction), int(hole_scale_px)
        self.edge_jump_m, self.edge_drop_prob = float(edge_jump_m), float(edge_drop_prob)
        self.disparity_step, self.noise_coef, self.max_range = (
            float(disparity_step),
            float(noise_coef),
            float(max_range),
        )
        self._rng = np.random.default_rng(0)

    def reset(self, *, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def _holes(self, shape: tuple[int, int]) -> np.ndarray:
        h, w = shape
        lh, lw = max(1, -(-h // self.hole_scale_px)), max(1, -(-w // self.hole_scale_px))
        field = cv2.resize(self._rng.random((lh, lw), dtype=np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
        k = int(round(self.hole_fraction * field.size))
        if k == 0:
            return np.zeros(shape, bool)
        threshold = np.partition(field.ravel(), field.size - k)[field.size - k]
        return field >= threshold

    def perturb(self, *, depth: np.ndarray) -> np.ndarray:
        """A noisy float32 copy of a (H, W) depth image in metres (0 = no reading stays 0)."""
        d = np.asarray(depth, dtype=np.float32)
        if d.ndim != 2:
            raise ValueError(f"noise '{self.id}': depth must be (H, W), got shape {d.shape}")
        rng = self._rng
        valid = d > 0
        out = d.copy()
        if self.edge_jump_m > 0:
            # Near / far depth in each 3x3 neighbourhood; a big gap marks a discontinuity.
            big = np.where(valid, d, np.float32(np.inf))
            near = cv2.erode(big, np.ones((3, 3), np.uint8))
            near = np.where(np.isfinite(near), near, d)  # no valid neighbour: no edge either
            far = cv2.dilate(d, np.ones((3, 3), np.uint8))
            edge = valid & ((far - near) > self.edge_jump_m)
            u = rng.random(d.shape, dtype=np.float32)
            blend = rng.random(d.shape, dtype=np.float32)
            flying = near + blend * (far - near)
            out = np.where(edge & (u >= self.edge_drop_prob), flying, out)
            valid = valid & ~(edge & (u < self.edge_drop_prob))
        if self.noise_coef > 0:
            out = out + rng.standard_normal(d.shape, dtype=np.float32) * (self.noise_coef * out * out)
        if self.disparity_step > 0:
            with np.errstate(divide="ignore", invalid="ignore"):
                disp = np.round((1.0 / out) / self.disparity_step) * self.disparity_step
                out = np.where(disp > 0, 1.0 / disp, 0.0).astype(np.float32)
        if self.hole_fraction > 0:
            valid = valid & ~self._holes(d.shape)
        valid = valid & (out > 0) & (out <= self.max_range)
        return np.where(valid, out, np.float32(0.0)).astype(np.float32)

    def apply(self, *, observation: Observation) -> Observation:
        return replace(observation, depth=self.perturb(depth=observation.depth))
