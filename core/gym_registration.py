"""Gymnasium ids for ExploreBench environments.

Gymnasium 1.x has no entry-point plugin group for environments, so the ids are registered by
:func:`register_envs`, which ``core.env`` calls on import. ``gym.make("core.env:explore/
ProceduralHouse-v0")`` imports the module and makes the env in one call.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from core.profiles import get_profile

ENV_IDS: dict[str, dict] = {
    # Small AVD-like flats with the avd-like map/motion profile; large MP3D-like houses with mp3d-like.
    "explore/ProceduralHouse-v0": {
        "backend": "pybullet",
        "backend_options": {"scene_set": "procedural-small"},
        "scenes": ["procedural-small/train-*"],
        "profile": "avd-like",
        "max_steps": get_profile("avd-like").t_exp_train,
    },
    "explore/ProceduralHouseLarge-v0": {
        "backend": "pybullet",
        "backend_options": {"scene_set": "procedural-large"},
        "scenes": ["procedural-large/train-*"],
        "profile": "mp3d-like",
        "max_steps": get_profile("mp3d-like").t_exp_train,
    },
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` once (re-importing is harmless)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="core.env:ExplorationEnv",
                kwargs=dict(kwargs),
                max_episode_steps=None,
                disable_env_checker=False,
            )
