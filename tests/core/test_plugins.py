"""Plugin manager and registry, tested with fake distributions written to a temporary folder.

Each fake distribution is a ``*.dist-info`` folder (METADATA + entry_points.txt) next to a
module, put on ``sys.path`` so importlib.metadata discovers it like an installed package.
Built-ins are left out (``builtins=False``) except where their loading is the point.
"""

from __future__ import annotations

import itertools
import sys
import textwrap
from pathlib import Path

import pytest

from core.errors import ConfigError, PluginValidationError, UnknownComponent
from core.plugins import Registry, get_plugin_manager, get_registry

_counter = itertools.count()

GOOD_REWARD = """
from core import hookimpl
from core.interfaces import Reward

class {cls}(Reward):
    id = "{rid}"
    def __init__(self, *, scale: float = 1.0, bonus: int = 0):
        self.scale, self.bonus = scale, bonus
    def reset(self, *, context):
        pass
    def __call__(self, *, transition):
        return self.scale

@hookimpl
def explore_register_rewards(register):
    register({cls})
"""


@pytest.fixture
def make_dist(make_distribution):
    """``make_dist(name, source, version=...)`` -> the module name of a fake installed plugin
    (the shared ``make_distribution`` fixture of core.testing)."""

    def make(dist: str, source: str, *, version: str = "0.1", ep_name: str | None = None) -> str:
        return make_distribution(dist, source, version=version, entry_point=ep_name)

    return make


def _registry() -> Registry:
    return Registry(get_plugin_manager(builtins=False))


def _broken_errors(registry: Registry) -> dict[str, str]:
    return {e.plugin: e.error for e in registry.entries() if e.status == "broken"}


def test_good_plugin_is_registered_with_provenance(make_dist):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"), version="1.2.3")
    reg = _registry()
    assert reg.ids("reward") == ["alpha-bonus"]
    assert reg.get("reward", "alpha-bonus").__name__ == "AlphaReward"
    (entry,) = [e for e in reg.entries() if e.id == "alpha-bonus"]
    assert (entry.kind, entry.distribution, entry.version, entry.status) == ("reward", "fake-alpha", "1.2.3", "ok")
    assert reg.provenance("reward", "alpha-bonus") == ("fake-alpha", "1.2.3")


def test_instantiate_validates_options(make_dist):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    reg = _registry()
    reward = reg.instantiate("reward", "alpha-bonus", {"scale": 0.5, "bonus": 2}, "exp.yaml: methods[0].reward.options")
    assert (reward.scale, reward.bonus) == (0.5, 2)
    with pytest.raises(ConfigError) as err:
        reg.instantiate("reward", "alpha-bonus", {"scal": 0.5}, "exp.yaml: methods[0].reward.options")
    assert str(err.value) == (
        "exp.yaml: methods[0].reward.options.scal: unknown option for reward 'alpha-bonus'; "
        "did you mean 'scale'? (its options: scale, bonus)"
    )
    with pytest.raises(ConfigError) as err:
        reg.instantiate("reward", "alpha-bonus", {"bonus": "many"}, "x.yaml: r.options")
    assert str(err.value).startswith("x.yaml: r.options.bonus: expected int, got str 'many'")


def test_duplicate_id_names_both_distributions_and_keeps_the_first(make_dist):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="shared-id"))
    make_dist("fake-beta", GOOD_REWARD.format(cls="BetaReward", rid="shared-id"))
    reg = _registry()
    assert reg.get("reward", "shared-id").__name__ == "AlphaReward"  # never overridden
    assert "fake-beta" not in _broken_errors(reg)  # only its claim to the id is refused
    (message,) = reg.refused_claims("reward", "shared-id")
    assert [e.plugin for e in reg.entries() if e.status == "refused"] == ["fake-beta"]
    assert "reward id 'shared-id'" in message
    assert "fake-alpha 0.1" in message and "fake-beta" in message
    assert "give the class in fake-beta another id" in message


def test_broken_plugin_components_raise_the_recorded_error(make_dist):
    # Registers a good id first, then a non-subclass: the whole plugin is broken.
    make_dist(
        "fake-gamma",
        """
        from core import hookimpl
        from core.interfaces import Reward
        class Fine(Reward):
            id = "gamma-fine"
            def reset(self, *, context): pass
            def __call__(self, *, transition): return 0.0
        class NotAReward:
            id = "gamma-bad"
        @hookimpl
        def explore_register_rewards(register):
            register(Fine)
            register(NotAReward)
    """,
    )
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    reg = _registry()
    assert reg.ids("reward") == ["alpha-bonus"]  # the registry stays usable
    with pytest.raises(PluginValidationError, match="does not subclass core.interfaces.Reward"):
        reg.get("reward", "gamma-fine")
    rows = [e for e in reg.entries() if e.distribution == "fake-gamma"]
    assert [(e.id, e.status) for e in rows] == [("gamma-fine", "broken")]
    assert not reg.plugin_manager.has_plugin("fake-gamma")  # its hooks are not callable either


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        (
            "class R(Reward):\n    id = 'Bad_Id'\n    def reset(self, *, context): pass\n"
            "    def __call__(self, *, transition): return 0.0\nTARGET = R",
            "should be a lower-case, dash-separated string like 'smooth-coverage', got 'Bad_Id'",
        ),
        ("class R(Reward):\n    id = 'half-done'\nTARGET = R", "is abstract; implement __call__, reset"),
        ("TARGET = 'not-a-class'", "register() expects a class or core.lazy(...), got str"),
    ],
    ids=["bad-id", "abstract", "not-a-class"],
)
def test_invalid_registrations_are_reported(make_dist, body, expected):
    make_dist(
        "fake-delta",
        "from core import hookimpl\nfrom core.interfaces import Reward\n"
        + body
        + "\n@hookimpl\ndef explore_register_rewards(register):\n    register(TARGET)\n",
    )
    reg = _registry()
    assert expected in _broken_errors(reg)["fake-delta"]
    assert reg.ids("reward") == []


def test_failing_import_is_wrapped_with_name_distribution_and_traceback(make_dist):
    make_dist("fake-epsilon", "import math\nVALUE = 1 / 0\n", version="2.0", ep_name="eps-plugin")
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    reg = _registry()
    message = _broken_errors(reg)["eps-plugin"]
    assert message.startswith("plugin 'eps-plugin' (fake_plugin_")
    assert "from distribution fake-epsilon 2.0 is broken: ZeroDivisionError: division by zero" in message
    assert "Traceback (most recent call last)" in message and "VALUE = 1 / 0" in message
    assert reg.ids("reward") == ["alpha-bonus"]


def test_misspelled_hook_fails_loudly_but_alone(make_dist):
    make_dist("fake-zeta", "from core import hookimpl\n@hookimpl\ndef explore_register_reward(register):\n    pass\n")
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    reg = _registry()
    assert "unknown hook 'explore_register_reward'" in _broken_errors(reg)["fake-zeta"]
    assert reg.ids("reward") == ["alpha-bonus"]


def test_unknown_id_suggests_and_lists_installed(make_dist):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    reg = _registry()
    with pytest.raises(UnknownComponent) as err:
        reg.get("reward", "alpha-bonsu")
    assert str(err.value).startswith(
        "unknown reward 'alpha-bonsu'; did you mean 'alpha-bonus'? Installed rewards: alpha-bonus."
    )
    with pytest.raises(UnknownComponent, match="unknown plugin kind 'rewards'; did you mean 'reward'"):
        reg.ids("rewards")


def test_disable_autoload_keeps_builtins_only(make_dist, monkeypatch):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    monkeypatch.setenv("EXPLORE_DISABLE_PLUGIN_AUTOLOAD", "1")
    pm = get_plugin_manager()
    loaded = {p.distribution for p in pm.provenance.values()} | {b.provenance.distribution for b in pm.broken}
    assert loaded == {"explore-bench"}  # built-ins come through their entry points (ok or not)
    monkeypatch.setenv("EXPLORE_DISABLE_PLUGIN_AUTOLOAD", "0")
    assert "alpha-bonus" in Registry(get_plugin_manager(builtins=False)).ids("reward")


def test_explore_plugins_selects_third_party_entry_points(make_dist, monkeypatch):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    make_dist("fake-beta", GOOD_REWARD.format(cls="BetaReward", rid="beta-bonus"))
    make_dist("fake-epsilon", "raise ImportError('never imported when not selected')\n")
    monkeypatch.setenv("EXPLORE_PLUGINS", "fake-beta")
    reg = _registry()
    assert reg.ids("reward") == ["beta-bonus"]
    assert reg.broken() == []


def test_get_registry_is_cached_until_refreshed(monkeypatch):
    import core.plugins

    monkeypatch.setattr(core.plugins, "_REGISTRY", None)  # restore the process-wide cache afterwards
    monkeypatch.setenv("EXPLORE_DISABLE_PLUGIN_AUTOLOAD", "1")
    first = get_registry(refresh=True)
    assert get_registry() is first
    assert get_registry(refresh=True) is not first


def test_option_types_are_not_coerced_from_strings_or_bools(make_dist):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    reg = _registry()
    where = "e.yaml: methods[0].reward.options"
    with pytest.raises(ConfigError, match=r"options.scale: expected float, got str '0.5'$"):
        reg.instantiate("reward", "alpha-bonus", {"scale": "0.5"}, where)
    with pytest.raises(ConfigError, match=r"options.bonus: expected int, got bool True$"):
        reg.instantiate("reward", "alpha-bonus", {"bonus": True}, where)
    assert reg.instantiate("reward", "alpha-bonus", {"scale": 2}, where).scale == 2.0  # int -> float is fine
    with pytest.raises(ConfigError, match=r"^e.yaml: methods\[0\].reward.options: reward 'alpha-bonus' rejected"):
        reg.instantiate("reward", "alpha-bonus", {}, where, injected={"unexpected": 1})


def test_plugin_without_constructor_has_no_options(make_dist):
    make_dist(
        "fake-eta",
        """
        from core import hookimpl
        from core.interfaces import Reward
        class Bare(Reward):
            id = "bare"
            def reset(self, *, context): pass
            def __call__(self, *, transition): return 0.0
        @hookimpl
        def explore_register_rewards(register):
            register(Bare)
    """,
    )
    reg = _registry()
    assert reg.instantiate("reward", "bare", {}, "w").id == "bare"
    with pytest.raises(ConfigError, match=r"^w.scale: unknown option for reward 'bare' \(its options: none\)$"):
        reg.validate_options("reward", "bare", {"scale": 1}, where="w")


# --------------------------------------------------------------------------- lazy registration

LAZY_PLUGIN = """
from core import hookimpl
from core.plugins import lazy

@hookimpl
def explore_register_rewards(register):
    register(lazy("{target}", id="{rid}"))
"""


def _lazy_target(tmp_path: Path, body: str) -> str:
    """A module (on the fixture's sys.path) for a lazy registration to point at."""
    module = f"fake_lazy_target_{next(_counter)}"
    (tmp_path / f"{module}.py").write_text(textwrap.dedent(body))
    return module


def test_lazy_component_is_imported_on_first_use(make_dist, tmp_path):
    module = _lazy_target(tmp_path, GOOD_REWARD.format(cls="HeavyReward", rid="heavy-bonus").split("@hookimpl")[0])
    make_dist("fake-lazy", LAZY_PLUGIN.format(target=f"{module}:HeavyReward", rid="heavy-bonus"))
    reg = _registry()
    assert reg.ids("reward") == ["heavy-bonus"]
    assert module not in sys.modules  # registering claimed the id without importing
    (row,) = [e for e in reg.entries() if e.id == "heavy-bonus"]
    assert row.status == "ok" and row.cls is None and row.lazy.target == f"{module}:HeavyReward"
    cls = reg.get("reward", "heavy-bonus")
    assert module in sys.modules and cls.__name__ == "HeavyReward" and cls.id == "heavy-bonus"
    assert reg.instantiate("reward", "heavy-bonus", {"bonus": 2}).bonus == 2
    sys.modules.pop(module, None)


@pytest.mark.parametrize(
    ("body", "target", "expected"),
    [
        (
            "import no_such_dependency_xyz\n",
            "{module}:R",
            "could not be imported: ModuleNotFoundError: No module named 'no_such_dependency_xyz'",
        ),
        ("X = 1\n", "{module}:Missing", "could not be imported: AttributeError"),
        (
            "from core.interfaces import Reward\nclass R(Reward):\n    id = 'other-id'\n"
            "    def reset(self, *, context): pass\n    def __call__(self, *, transition): return 0.0\n",
            "{module}:R",
            "the class's id is 'other-id', not 'heavy-bonus'",
        ),
        ("class R:\n    id = 'heavy-bonus'\n", "{module}:R", "does not subclass core.interfaces.Reward"),
    ],
    ids=["import-fails", "no-such-class", "id-mismatch", "wrong-interface"],
)
def test_broken_lazy_component_is_reported_when_used(make_dist, tmp_path, body, target, expected):
    module = _lazy_target(tmp_path, body)
    make_dist("fake-lazy", LAZY_PLUGIN.format(target=target.format(module=module), rid="heavy-bonus"))
    reg = _registry()
    assert reg.ids("reward") == ["heavy-bonus"]  # nothing is imported until the component is used
    with pytest.raises(PluginValidationError) as err:
        reg.get("reward", "heavy-bonus")
    message = str(err.value)
    assert "reward 'heavy-bonus' (registered lazily as" in message and expected in message
    assert "from distribution fake-lazy 0.1" in message
    # from then on it is listed as broken, and asking again gives the same error
    (row,) = [e for e in reg.entries() if e.id == "heavy-bonus"]
    assert row.status == "broken" and expected in row.error
    with pytest.raises(PluginValidationError, match="belongs to a broken plugin"):
        reg.get("reward", "heavy-bonus")
    sys.modules.pop(module, None)


def test_entries_resolve_lists_a_broken_lazy_component(make_dist, tmp_path):
    module = _lazy_target(tmp_path, "raise RuntimeError('boom at import')\n")
    make_dist("fake-lazy", LAZY_PLUGIN.format(target=f"{module}:R", rid="heavy-bonus"))
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    reg = _registry()
    rows = {e.id: e for e in reg.entries(resolve=True)}
    assert rows["heavy-bonus"].status == "broken" and "RuntimeError: boom at import" in rows["heavy-bonus"].error
    assert rows["alpha-bonus"].status == "ok" and reg.ids("reward") == ["alpha-bonus"]


def test_lazy_id_clash_is_caught_at_registration(make_dist, tmp_path):
    make_dist("fake-alpha", GOOD_REWARD.format(cls="AlphaReward", rid="alpha-bonus"))
    make_dist("fake-lazy", LAZY_PLUGIN.format(target="anything:Whatever", rid="alpha-bonus"))
    reg = _registry()
    assert (
        "reward id 'alpha-bonus' (anything:Whatever) is already registered by distribution fake-alpha"
        in reg.refused_claims("reward", "alpha-bonus")[0]
    )


@pytest.mark.slow  # 10 s in the full suite, -n 2 on 2 busy cores (2026-12-16)
def test_building_the_builtin_registry_does_not_import_torch():
    import subprocess

    code = (
        "import sys\nfrom core.plugins import get_registry\nr = get_registry()\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
        "assert {'ppo', 'imitation'} <= set(r.ids('trainer')) and 'curiosity' in r.ids('reward')\n"
        "r.get('trainer', 'ppo')\nassert 'torch' in sys.modules\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=Path(__file__).resolve().parents[2]
    )
    assert done.returncode == 0, done.stderr


def test_the_registry_is_typed_by_interface_and_passed_explicitly():
    from core.env import ExplorationEnv
    from core.errors import UnknownComponent
    from core.interfaces import Reward, SceneBackend
    from core.testing.room_backend import SyntheticRoomBackend
    from explore_plugins.paradigms.novelty import NoveltyReward

    registry = get_registry()
    assert registry.get(Reward, "novelty") is NoveltyReward is registry.get("reward", "novelty")
    assert isinstance(registry.instantiate(Reward, "novelty", {"cell_width": 1.0}), NoveltyReward)
    with pytest.raises(UnknownComponent, match="int is not a plugin interface"):
        registry.get(int, "novelty")  # type: ignore[call-overload]

    class Room(SyntheticRoomBackend):
        id = "explicit-room"

    class OneRoom(Registry):  # a registry that knows one backend, passed to the env explicitly
        def __init__(self):
            pass

        def instantiate(self, kind, id, options=None, where="", *, injected=None):
            assert kind is SceneBackend and id == "explicit-room"
            return Room(**(injected or {}))

    env = ExplorationEnv(backend="explicit-room", registry=OneRoom(), profile="avd-like")
    assert isinstance(env.backend, Room)
