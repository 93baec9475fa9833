"""Entry point ``backends-graph``: registers the ``graph`` backend and the ``depth-avd`` noise model."""

from __future__ import annotations

from backends.graph.backend import GraphBackend
from backends.graph.noise import AVDDepthNoise
from core import hookimpl


@hookimpl
def explore_register_backends(register) -> None:
    register(GraphBackend)


@hookimpl
def explore_register_noise_models(register) -> None:
    register(AVDDepthNoise)
