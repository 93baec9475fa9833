"""Registers the learning plugins: trainers ``ppo`` and ``imitation``; policies ``learned`` and
``imitation-random`` / ``imitation-landmarks`` / ``imitation-objects``."""

from __future__ import annotations

from core import hookimpl
from explore_plugins.learning.imitation import ImitationTrainer
from explore_plugins.learning.learned_policy import (
    ImitationLandmarksPolicy,
    ImitationObjectsPolicy,
    ImitationRandomPolicy,
    LearnedPolicy,
)
from explore_plugins.learning.ppo import PPOTrainer


@hookimpl
def explore_register_trainers(register):
    register(PPOTrainer)
    register(ImitationTrainer)


@hookimpl
def explore_register_policies(register):
    for cls in (LearnedPolicy, ImitationRandomPolicy, ImitationLandmarksPolicy, ImitationObjectsPolicy):
        register(cls)
