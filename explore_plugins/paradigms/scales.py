"""Reward scales per map profile (paper Section 3), shared by the paradigm rewards.

The scales live on the profile (``core.profiles.Profile.reward_scale(id)``). A reward's ``scale``
option overrides them; ``None`` means "the paper's value for the episode's profile", resolved at
``reset`` (before the first reset the mp3d-like value is used).
"""

from __future__ import annotations

from core.errors import ConfigError
from core.profiles import PROFILE_NAMES, get_profile

PROFILES = PROFILE_NAMES

# paradigm id -> scale per profile, in the order of PROFILE_NAMES (avd-like, mp3d-like); read off
# the profiles, kept for callers of the old table.
REWARD_SCALES: dict[str, tuple[float, ...]] = {
    rid: tuple(get_profile(name).reward_scale(rid) for name in PROFILE_NAMES)
    for rid, _ in get_profile(PROFILE_NAMES[0]).reward_scales
}


def scale_for(*, reward_id: str, profile: str, override: float | None) -> float:
    """The scale a reward uses in an episode of ``profile``."""
    if override is not None:
        return float(override)
    try:
        name = get_profile(profile).name
    except ConfigError as e:
        raise ConfigError(f"reward '{reward_id}': {e}") from None
    return get_profile(name).reward_scale(reward_id)


def check_scale(*, reward_id: str, scale: float | None) -> None:
    if scale is not None and not (isinstance(scale, (int, float)) and scale >= 0):
        raise ConfigError(f"reward '{reward_id}' options.scale: expected a number >= 0 or null, got {scale!r}")
