"""Odometry noise: truncated-Gaussian perturbation of each motion component (paper, Sec. 5.2).

The paper adds to every component of the measured motion (forward, left, turn) a perturbation
``eps ~ N(0, sigma = eta * Delta_a)`` truncated at ``+-eta * Delta_a`` (one sigma), where
``Delta_a`` is the *action magnitude*: the motion the action commands (0.25 m / 10 deg on
mp3d-like, 0.3 m / 30 deg on avd-like), not what was carried out. So a forward move blocked by
a wall (measured motion 0) still reads as noisy motion. The env hands the commanded motion over
through :meth:`set_commanded` (the ``uses_commanded_motion`` capability); used without an env,
the model falls back to the measured motion. The authors' codebase instead multiplied the motion
by ``(1 + eps)`` with ``eps ~ N(0, eta)`` truncated at two sigma; it is kept as ``variant:
codebase`` (scaled by the measured motion, as that codebase did). The env sums the noisy
readings into the pose estimate, so the noise accumulates over an episode.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, ClassVar, Literal

import numpy as np

from core.errors import ConfigError
from core.interfaces import NoiseModel
from core.options import Opt
from core.types import Observation, OdometryDelta

_VARIANTS = ("paper", "codebase")


class TruncatedGaussianOdometryNoise(NoiseModel):
    """Per-step truncated-Gaussian noise on the odometry delta; ``eta`` scales it with the motion."""

    id = "odometry-truncated-gaussian"
    description = "odometry delta + truncated Gaussian(0, eta*|delta|) per component (paper) or x(1+eps) (codebase)"
    kind: ClassVar[Literal["odometry"]] = "odometry"
    uses_commanded_motion: ClassVar[bool] = True

    def __init__(
        self,
        *,
        eta: Annotated[float, Opt("noise scale: perturbation ~ truncated Gaussian(0, eta * motion)", ge=0)] = 0.15,
        variant: Annotated[
            str, Opt("paper: truncated at eta * motion; codebase: (1 + eps), at 2 sigma", choices=_VARIANTS)
        ] = "paper",
    ) -> None:
        if not (isinstance(eta, (int, float)) and eta >= 0.0):
            raise ConfigError(f"noise '{self.id}' option eta: expected a number >= 0, got {eta!r}")
        if variant not in _VARIANTS:
            raise ConfigError(f"noise '{self.id}' option variant: expected one of {_VARIANTS}, got {variant!r}")
        self.eta = float(eta)
        self.variant = variant
        # One sigma truncation in the paper, two in the codebase; truncnorm takes bounds in sigmas.
        self._bound = 1.0 if variant == "paper" else 2.0
        self._rng = np.random.default_rng(0)
        self._commanded: OdometryDelta | None = None

    def reset(self, *, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._commanded = None

    def set_commanded(self, *, commanded: OdometryDelta) -> None:
        self._commanded = commanded

    def sample_unit(self, *, size: int | tuple[int, ...]) -> np.ndarray:
        """Standard truncated-normal draws in sigma units (exposed for statistical tests)."""
        from scipy.stats import truncnorm  # imported on use: scipy.stats costs ~0.5 s at plugin load

        return truncnorm.rvs(-self._bound, self._bound, size=size, random_state=self._rng)

    def perturb(self, *, delta: np.ndarray, commanded: np.ndarray | None = None) -> np.ndarray:
        """Noisy copies of motion vectors ``delta`` (..., 3) (forward, left, turn); the spread is
        ``eta * |commanded|`` per component (``commanded`` defaults to ``delta``)."""
        delta = np.asarray(delta, dtype=np.float64)
        magnitude = np.abs(
            delta if commanded is None else np.broadcast_to(np.asarray(commanded, np.float64), delta.shape)
        )
        unit = self.sample_unit(size=delta.shape)
        # Both variants perturb by unit * eta * |Delta_a|; they differ in the truncation bound
        # (x(1+eps) with eps ~ N(0, eta) is delta + delta*eta*unit, same spread up to sign) and in
        # which magnitude scales it (commanded in the paper, measured in the codebase).
        return delta + unit * self.eta * magnitude

    def apply(self, *, observation: Observation) -> Observation:
        commanded = None
        if self.variant == "paper" and self._commanded is not None:
            c = self._commanded
            commanded = np.array([c.forward, c.left, c.turn])
        noisy = self.perturb(
            delta=np.array([observation.delta.forward, observation.delta.left, observation.delta.turn]),
            commanded=commanded,
        )
        return replace(
            observation, delta=OdometryDelta(forward=float(noisy[0]), left=float(noisy[1]), turn=float(noisy[2]))
        )
