"""Odometry noise: truncated-Gaussian perturbation of each motion component (SPEC section 6).

The paper perturbs every component ``Delta_a`` of the measured motion (forward, left, turn) by
``eps ~ N(0, sigma = eta * |Delta_a|)`` truncated at ``+-eta * |Delta_a|``, i.e. at one sigma.
The authors' codebase instead multiplied the motion by ``(1 + eps)`` with ``eps ~ N(0, eta)``
truncated at two sigma; it is kept as ``variant: codebase``. The env sums the noisy readings
into the pose estimate, so the noise accumulates over an episode.
"""

from __future__ import annotations

from dataclasses import replace
from typing import ClassVar, Literal

import numpy as np

from core.errors import ConfigError
from core.interfaces import NoiseModel
from core.types import Observation, OdometryDelta

_VARIANTS = ("paper", "codebase")


class TruncatedGaussianOdometryNoise(NoiseModel):
    """Per-step truncated-Gaussian noise on the odometry delta; ``eta`` scales it with the motion."""

    id = "odometry-truncated-gaussian"
    description = "odometry delta + truncated Gaussian(0, eta*|delta|) per component (paper) or x(1+eps) (codebase)"
    kind: ClassVar[Literal["odometry"]] = "odometry"

    def __init__(self, *, eta: float = 0.15, variant: str = "paper") -> None:
        if not (isinstance(eta, (int, float)) and eta >= 0.0):
            raise ConfigError(f"noise '{self.id}' option eta: expected a number >= 0, got {eta!r}")
        if variant not in _VARIANTS:
            raise ConfigError(f"noise '{self.id}' option variant: expected one of {_VARIANTS}, got {variant!r}")
        self.eta = float(eta)
        self.variant = variant
        # One sigma truncation in the paper, two in the codebase; truncnorm takes bounds in sigmas.
        self._bound = 1.0 if variant == "paper" else 2.0
        self._rng = np.random.default_rng(0)

    def reset(self, *, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def sample_unit(self, *, size: int | tuple[int, ...]) -> np.ndarray:
        """Standard truncated-normal draws in sigma units (exposed for statistical tests)."""
        from scipy.stats import truncnorm  # imported on use: scipy.stats costs ~0.5 s at plugin load

        return truncnorm.rvs(-self._bound, self._bound, size=size, random_state=self._rng)

    def perturb(self, *, delta: np.ndarray) -> np.ndarray:
        """Noisy copies of motion vectors ``delta`` (..., 3) (forward, left, turn)."""
        delta = np.asarray(delta, dtype=np.float64)
        unit = self.sample_unit(size=delta.shape)
        # Both variants perturb by unit * eta * |delta_a|; they differ only in the truncation bound
        # (x(1+eps) with eps ~ N(0, eta) is delta + delta*eta*unit, same spread up to sign).
        return delta + unit * self.eta * np.abs(delta)

    def apply(self, *, observation: Observation) -> Observation:
        noisy = self.perturb(
            delta=np.array([observation.delta.forward, observation.delta.left, observation.delta.turn])
        )
        return replace(
            observation, delta=OdometryDelta(forward=float(noisy[0]), left=float(noisy[1]), turn=float(noisy[2]))
        )
