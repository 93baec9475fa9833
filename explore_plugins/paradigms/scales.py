"""Reward scales per map profile (paper Section 3), shared by the paradigm rewards.

A reward's ``scale`` option overrides the table; ``None`` means "the paper's value for the episode's
profile", resolved at ``reset`` (before the first reset the mp3d-like value is used).
"""

from __future__ import annotations

from core.errors import ConfigError
from core.profiles import PROFILE_NAMES, get_profile

PROFILES = PROFILE_NAMES

# paradigm id -> scale per profile, in the order of core.profiles.PROFILE_NAMES (avd-like, mp3d-like)
REWARD_SCALES: dict[str, tuple[float, float]] = {
    "area-coverage": (0.01, 0.001),
    "smooth-coverage": (0.3, 0.3),
    "novelty": (0.1, 0.1),
    "objects-coverage": (1.0, 0.3),
    "landmarks-coverage": (1.0, 1.0),
    "curiosity": (0.001, 0.0001),
    "reconstruction": (0.1, 1.0),
}


def scale_for(*, reward_id: str, profile: str, override: float | None) -> float:
    """The scale a reward uses in an episode of ``profile``."""
    if override is not None:
        return float(override)
    try:
        name = get_profile(profile).name
    except ConfigError as e:
        raise ConfigError(f"reward '{reward_id}': {e}") from None
    return REWARD_SCALES[reward_id][PROFILES.index(name)]


def check_scale(*, reward_id: str, scale: float | None) -> None:
    if scale is not None and not (isinstance(scale, (int, float)) and scale >= 0):
        raise ConfigError(f"reward '{reward_id}' options.scale: expected a number >= 0 or null, got {scale!r}")
