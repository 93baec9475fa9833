"""Registers the paradigm rewards: ``novelty``, ``area-coverage``, ``smooth-coverage``,
``objects-coverage``, ``landmarks-coverage`` and ``curiosity``."""

from __future__ import annotations

from core import hookimpl
from explore_plugins.paradigms.coverage import (
    AreaCoverageReward,
    LandmarksCoverageReward,
    ObjectsCoverageReward,
    SmoothCoverageReward,
)
from explore_plugins.paradigms.curiosity import CuriosityReward
from explore_plugins.paradigms.novelty import NoveltyReward

REWARDS = (
    NoveltyReward,
    AreaCoverageReward,
    SmoothCoverageReward,
    ObjectsCoverageReward,
    LandmarksCoverageReward,
    CuriosityReward,
)


@hookimpl
def explore_register_rewards(register):
    for cls in REWARDS:
        register(cls)
