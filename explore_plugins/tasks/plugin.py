"""Entry-point module of the built-in downstream tasks: registers ``pointnav``."""

from __future__ import annotations

from core import hookimpl
from explore_plugins.tasks.pointnav import PointNavTask


@hookimpl
def explore_register_tasks(register):
    register(PointNavTask)
