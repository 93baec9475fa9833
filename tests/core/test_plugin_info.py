"""`explore info`, option schemas (Annotated[..., Opt]) and `explore validate` building every component."""

import json
import textwrap
from typing import Annotated

import pytest

from core.cli import main
from core.errors import ConfigError
from core.options import Opt, describe_options, validate_options


class _Plugin:
    id = "opt-demo"

    def __init__(
        self,
        *,
        rate: Annotated[float, Opt("learning rate", gt=0, le=1)] = 0.1,
        mode: Annotated[str, Opt("how", choices=("a", "b"))] = "a",
        count: int = 3,
    ) -> None:
        pass


def test_option_ranges_and_choices_name_plugin_option_range_and_key_path():
    where = "exp.yaml: methods[0].reward.options"
    assert validate_options(_Plugin, kind="reward", options={"rate": 1, "mode": "b"}, where=where) == {
        "rate": 1.0,
        "mode": "b",
    }
    with pytest.raises(ConfigError) as err:
        validate_options(_Plugin, kind="reward", options={"rate": 0}, where=where)
    assert str(err.value) == (
        "exp.yaml: methods[0].reward.options.rate: option 'rate' of reward 'opt-demo' must be in (0, 1] (float), got 0.0"
    )
    with pytest.raises(ConfigError, match=r"options.mode: option 'mode' of reward 'opt-demo' must be one of 'a', 'b'"):
        validate_options(_Plugin, kind="reward", options={"mode": "c"}, where=where)
    with pytest.raises(ConfigError, match=r"options.rate: expected float, got str 'fast'"):
        validate_options(_Plugin, kind="reward", options={"rate": "fast"}, where=where)
    with pytest.raises(ConfigError, match=r"options.rte: unknown option for reward 'opt-demo'; did you mean 'rate'"):
        validate_options(_Plugin, kind="reward", options={"rte": 0.5}, where=where)


def test_describe_options_lists_type_default_range_and_doc():
    rows = describe_options(_Plugin, kind="reward")
    assert rows[0] == {"name": "rate", "type": "float", "default": 0.1, "allowed": "in (0, 1]", "doc": "learning rate"}
    assert rows[1]["allowed"] == "one of 'a', 'b'" and rows[2] == {
        "name": "count",
        "type": "int",
        "default": 3,
        "allowed": "",
        "doc": "",
    }


def test_explore_info_text_json_and_unknown_ids(capsys):
    assert main(["info", "novelty", "--format", "json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["kind"] == "reward" and info["distribution"] == "explore-bench"
    assert [o["name"] for o in info["options"]] == ["scale", "cell_width"]
    assert info["options"][1]["allowed"] == "> 0" and info["capabilities"]["rewards_from_batch"] is False
    assert main(["info", "curiosity"]) == 0
    out = capsys.readouterr().out
    assert "reward 'curiosity'" in out and "rewards_from_batch=True" in out and "uses_policy_features=True" in out
    assert main(["info", "frontiers"]) == 2
    assert "unknown plugin id 'frontiers'; did you mean 'frontier'?" in capsys.readouterr().err


def test_validate_builds_every_component_and_reports_a_constructor_error(tmp_path, capsys):
    good = tmp_path / "good.yaml"
    good.write_text(
        textwrap.dedent("""\
        name: build-check
        backend: pybullet
        scenes: {set: procedural-small, split: test, count: 1}
        env: {profile: avd-like, max_steps: 20}
        methods:
          - {name: frontier, policy: frontier, reward: {id: novelty, options: {cell_width: 0.5}}}
        metrics: [area-visited]
    """)
    )
    assert main(["validate", str(good)]) == 0
    assert "component(s) built" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    # frontier's own constructor rejects t_max 0 (a check the signature's types cannot express)
    bad.write_text(good.read_text().replace("policy: frontier,", "policy: {id: frontier, options: {t_max: 0}},"))
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}" in err and "methods[0].policy.options" in err and "t_max" in err
    bad.write_text(good.read_text().replace("cell_width: 0.5", "cell_width: -1"))
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "methods[0].reward.options.cell_width: option 'cell_width' of reward 'novelty' must be > 0" in err
