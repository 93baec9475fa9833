"""`Opt` ranges and choices on the built-in non-reward plugins (policies, metrics, tasks, noise
models, backends): `explore validate` names the file, key path, plugin, option and what is allowed."""

from __future__ import annotations

import inspect
import textwrap

import pytest

from core.cli import main
from core.config import load_experiment, resolve
from core.errors import ConfigError
from core.interfaces import PLUGIN_KINDS
from core.options import _params, describe_options, option_meta
from core.plugins import get_registry

_BASE = """\
name: option-schemas
backend: {id: pybullet, options: {renderer: tiny}}
scenes: {set: procedural-small, split: test, count: 1}
env: {profile: avd-like, noise: [{id: odometry-truncated-gaussian, options: {eta: 0.1}}, {id: depth-noise, options: {noise_std: 0.01}}]}
methods:
  - {name: frontier, policy: {id: frontier, options: {t_max: 10}}}
  - {name: oracle, policy: {id: oracle-random, options: {goal_choice: coverage}}}
metrics: [{id: area-visited, options: {normaliser: none}}]
tasks: [{id: pointnav, options: {t_nav: 100}}]
"""

CASES = [
    ("t_max: 10", "t_max: 0", "methods[0].policy.options.t_max: option 't_max' of policy 'frontier' must be >= 1 (int | None), got 0"),
    ("t_max: 10", "t_max: ten", "methods[0].policy.options.t_max: expected int | None, got str 'ten' (Input should be a valid integer, unable to parse string as an integer)"),
    ("t_max: 10", "t_maks: 10", "methods[0].policy.options.t_maks: unknown option for policy 'frontier'; did you mean 't_max'? (its options: n_fail, t_max, top_k, crop_m, reach_m, close_px)"),
    ("goal_choice: coverage", "goal_choice: random", "methods[1].policy.options.goal_choice: option 'goal_choice' of policy 'oracle-random' must be one of 'coverage', 'nearest' (str), got 'random'"),
    ("normaliser: none", "normaliser: sweep", "metrics[0].options.normaliser: option 'normaliser' of metric 'area-visited' must be one of 'none', 'reachable' (str), got 'sweep'"),
    ("t_nav: 100", "t_nav: -5", "tasks[0].options.t_nav: option 't_nav' of task 'pointnav' must be >= 1 (int | None), got -5"),
    ("eta: 0.1", "eta: -0.1", "env.noise[0].options.eta: option 'eta' of noise 'odometry-truncated-gaussian' must be >= 0 (float), got -0.1"),
    ("noise_std: 0.01", "noise_std: 11.0", "env.noise[1].options.noise_std: option 'noise_std' of noise 'depth-noise' must be in [0, 10] (float), got 11.0"),
    ("renderer: tiny", "renderer: opengl", "backend.options.renderer: option 'renderer' of backend 'pybullet' must be one of 'tiny', 'egl' (str), got 'opengl'"),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "message"), CASES, ids=[c[2].split(":")[0] for c in CASES])
def test_validate_reports_range_type_and_unknown_options_of_every_kind(tmp_path, old, new, message):
    path = tmp_path / "exp.yaml"
    path.write_text(textwrap.dedent(_BASE))
    resolve(load_experiment(path), get_registry())  # the file as given is valid
    path.write_text(textwrap.dedent(_BASE).replace(old, new))
    with pytest.raises(ConfigError) as err:
        resolve(load_experiment(path), get_registry())
    assert str(err.value) == f"{path}: {message}"


def test_explore_validate_prints_it_with_exit_code_2(tmp_path, capsys):
    path = tmp_path / "exp.yaml"
    graph = textwrap.dedent(_BASE).replace(
        "{id: pybullet, options: {renderer: tiny}}", "{id: graph, options: {forward_cone_deg: 95}}"
    )
    path.write_text(graph)
    assert main(["validate", str(path)]) == 2
    assert (f"{path}: backend.options.forward_cone_deg: option 'forward_cone_deg' of backend 'graph' must be in (0, 90)"
            in capsys.readouterr().err)  # fmt: skip


def test_every_builtin_option_has_a_doc_and_every_range_is_met_by_its_default():
    registry = get_registry()
    undocumented, bad_defaults = [], []
    for kind in PLUGIN_KINDS:
        for pid in registry.ids(kind):
            cls = registry.get(kind, pid)
            if not getattr(cls, "__module__", "").startswith(("explore_plugins.", "backends.")):
                continue  # third-party plugins installed beside us are not ours to check
            for row in describe_options(cls, kind=kind):
                if not row["doc"]:
                    undocumented.append(f"{kind} {pid}.{row['name']}")
            for p in _params(cls)[0]:  # the declared defaults against their own ranges
                _, meta = option_meta(p.annotation)
                if meta is not None and p.default is not inspect.Parameter.empty and meta.violated(p.default):
                    bad_defaults.append(f"{kind} {pid}.{p.name}")
    assert undocumented == [] and bad_defaults == []
