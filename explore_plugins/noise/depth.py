"""Depth-sensor noise: missing readings (pixels and patches), depth-proportional Gaussian noise
and quantisation, each switched by its own option.

Missing readings are set to 0, the framework's "no valid reading" value, so the occupancy map
skips them exactly as it skips real sensor dropouts. All of it is vectorised over the image.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, ClassVar, Literal

import numpy as np

from core.errors import ConfigError
from core.interfaces import NoiseModel
from core.options import Opt
from core.types import Observation


class DepthNoise(NoiseModel):
    """Holes, Gaussian noise with std ``noise_std * depth`` and quantisation of the depth image."""

    id = "depth-noise"
    description = "depth holes (pixels + patches), Gaussian noise proportional to depth, quantisation"
    kind: ClassVar[Literal["depth"]] = "depth"

    def __init__(
        self,
        *,
        pixel_dropout: Annotated[float, Opt("fraction of pixels set to 0 (missing)", ge=0, le=1)] = 0.005,
        hole_patches: Annotated[float, Opt("mean number of missing patches per frame", ge=0, le=1e6)] = 1.0,
        hole_max_px: Annotated[int, Opt("largest patch side, pixels", ge=1, le=1e6)] = 8,
        noise_std: Annotated[float, Opt("Gaussian depth noise std per metre of depth", ge=0, le=10)] = 0.01,
        quantisation_m: Annotated[float, Opt("depth quantisation step, metres (0: none)", ge=0, le=10)] = 0.0,
        max_depth: Annotated[float, Opt("readings beyond this are missing", gt=0, le=1e6)] = 10.0,
    ) -> None:
        checks = {
            "pixel_dropout": (pixel_dropout, 0.0, 1.0),
            "hole_patches": (hole_patches, 0.0, 1e6),
            "hole_max_px": (hole_max_px, 1, 1e6),
            "noise_std": (noise_std, 0.0, 10.0),
            "quantisation_m": (quantisation_m, 0.0, 10.0),
            "max_depth": (max_depth, 1e-6, 1e6),
        }
        for name, (value, lo, hi) in checks.items():
            if not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise ConfigError(f"noise '{self.id}' option {name}: expected a number in [{lo}, {hi}], got {value!r}")
        self.pixel_dropout = float(pixel_dropout)
        self.hole_patches = float(hole_patches)
        self.hole_max_px = int(hole_max_px)
        self.noise_std = float(noise_std)
        self.quantisation_m = float(quantisation_m)
        self.max_depth = float(max_depth)
        self._rng = np.random.default_rng(0)

    def reset(self, *, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def perturb(self, *, depth: np.ndarray) -> np.ndarray:
        """A noisy float32 copy of a (H, W) depth image in metres (0 = invalid stays 0)."""
        d = np.asarray(depth, dtype=np.float32)
        h, w = d.shape
        rng = self._rng
        valid = d > 0
        out = d.copy()
        if self.noise_std > 0:
            out = out + rng.standard_normal(d.shape).astype(np.float32) * (self.noise_std * d)
        if self.quantisation_m > 0:
            out = np.round(out / self.quantisation_m) * self.quantisation_m
        holes = np.zeros(d.shape, bool)
        if self.pixel_dropout > 0:
            holes |= rng.random(d.shape) < self.pixel_dropout
        n_patches = int(rng.poisson(self.hole_patches)) if self.hole_patches > 0 else 0
        if n_patches:
            # (K, 1, 1) patch centres and half-sizes broadcast against the pixel grid.
            rc = rng.integers(0, h, size=(n_patches, 1, 1))
            cc = rng.integers(0, w, size=(n_patches, 1, 1))
            half = rng.integers(1, self.hole_max_px + 1, size=(n_patches, 1, 1)) / 2.0
            rows, cols = np.arange(h)[None, :, None], np.arange(w)[None, None, :]
            holes |= ((np.abs(rows - rc) <= half) & (np.abs(cols - cc) <= half)).any(axis=0)
        out = np.clip(out, 0.0, self.max_depth)
        out[holes | ~valid] = 0.0
        return out.astype(np.float32)

    def apply(self, *, observation: Observation) -> Observation:
        return replace(observation, depth=self.perturb(depth=observation.depth))
