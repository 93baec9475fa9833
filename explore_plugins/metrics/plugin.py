"""Entry-point module of the built-in metrics: registers area-, objects- and landmarks-visited."""

from __future__ import annotations

from core import hookimpl
from explore_plugins.metrics.visitation import AreaVisited, LandmarksVisited, ObjectsVisited


@hookimpl
def explore_register_metrics(register):
    register(AreaVisited)
    register(ObjectsVisited)
    register(LandmarksVisited)
