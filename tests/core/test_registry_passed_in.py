"""Plugins that build other plugins (the graph backend's source backend, the imitation trainer's
expert, the reconstruction trainer's expert) use the registry passed in, not the module-global one."""

from __future__ import annotations

import pickle
import sys

import pytest

from core import hookimpl
from core.errors import ConfigError, UnknownComponent
from core.interfaces import Policy
from core.options import describe_options
from core.plugins import Provenance, Registry, get_plugin_manager, get_registry
from core.testing.room_backend import BoxRoomBackend
from core.types import Action


class OnlyHereExpert(Policy):
    """A policy no installed distribution provides: only the registry below knows it."""

    id = "only-here-expert"

    def reset(self, *, context, seed):
        pass

    def act(self, *, observation, info):
        return int(Action.TURN_LEFT)


class OnlyHereRoom(BoxRoomBackend):
    """A backend no installed distribution provides; keeps the options it was built with."""

    id = "only-here-room"

    def __init__(self, **options):
        super().__init__(**options)
        self.options = options


@hookimpl
def explore_register_backends(register):
    register(OnlyHereRoom)


@hookimpl
def explore_register_policies(register):
    register(OnlyHereExpert)


@pytest.fixture(scope="module")
def registry() -> Registry:
    pm = get_plugin_manager()
    pm.register_plugin(
        sys.modules[__name__],
        provenance=Provenance(name="registry-tests", module=__name__, distribution="registry-tests", version="1.0"),
    )
    return Registry(pm)


def test_the_graph_backend_builds_its_source_backend_from_the_registry_that_built_it(registry):
    graph = registry.instantiate("backend", "graph", {"source_backend": "only-here-room",
                                                      "source_options": {"half_x": 3.0}})  # fmt: skip
    source = graph._make_source()
    assert isinstance(source, OnlyHereRoom) and source.options["half_x"] == 3.0
    # The installed plugins' registry does not know that backend: the global one was not used.
    with pytest.raises(UnknownComponent, match="unknown backend 'only-here-room'"):
        get_registry().get("backend", "only-here-room")
    assert "registry" not in {row["name"] for row in describe_options(type(graph), kind="backend")}
    with pytest.raises(ConfigError, match="registry: option of backend 'graph' is set by ExploreBench"):
        registry.validate_options("backend", "graph", {"registry": None}, where="backend.options")


def test_the_imitation_expert_comes_from_the_registry_passed_in(registry):
    from explore_plugins.learning.imitation import ExpertFactory, expert_class

    assert expert_class("only-here-expert", registry=registry) is OnlyHereExpert
    factory = ExpertFactory(expert="only-here-expert", options={}, registry=registry)
    assert isinstance(factory(), OnlyHereExpert)
    # Across a process boundary the registry stays behind (the worker uses its own), like EnvFactory.
    assert pickle.loads(pickle.dumps(factory)).registry is None
    with pytest.raises(UnknownComponent, match="unknown policy 'only-here-expert'"):
        expert_class("only-here-expert")  # the installed plugins do not hold it
