"""Registers the learned downstream tasks and what they need: tasks ``view-localization`` and
``reconstruction``, the trainers of their models (same ids) and the ``reconstruction`` paradigm
reward. All need torch, so they register lazily (paper Sec. 3.4 and 4.2; docs/contracts.md)."""

from __future__ import annotations

from core import hookimpl
from core.plugins import lazy

TASKS = {
    "view-localization": "explore_plugins.tasks.view_localization.task:ViewLocalizationTask",
    "reconstruction": "explore_plugins.tasks.reconstruction.task:ReconstructionTask",
}
TRAINERS = {
    "view-localization": "explore_plugins.tasks.view_localization.trainer:ViewLocalizationTrainer",
    "reconstruction": "explore_plugins.tasks.reconstruction.trainer:ReconstructionTrainer",
}
REWARDS = {"reconstruction": "explore_plugins.tasks.reconstruction.reward:ReconstructionReward"}


@hookimpl
def explore_register_tasks(register):
    for cid, target in TASKS.items():
        register(lazy(target, id=cid))


@hookimpl
def explore_register_trainers(register):
    for cid, target in TRAINERS.items():
        register(lazy(target, id=cid))


@hookimpl
def explore_register_rewards(register):
    for cid, target in REWARDS.items():
        register(lazy(target, id=cid))
