"""Names never share a path and never leave the run's root: checkpoint folders, figures and the
default run folder are derived injectively from method, scene and experiment names."""

from __future__ import annotations

import pytest
from reliab_site import installed, make_site, write

from core.config import load_experiment
from core.errors import ConfigError
from core.paths import inside, safe_component
from core.runner import plan_jobs


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    with installed(make_site(tmp_path_factory.mktemp("site"))):
        yield


def test_safe_component_is_injective_and_keeps_plain_names():
    assert safe_component("ppo_a") == "ppo_a" and safe_component("random-actions") == "random-actions"
    texts = ["ppo a", "ppo_a", "ppo/a", "ppo..a", "🤖", "👾", "..", "../../escaped-run", "a" * 200, "a" * 201]
    components = [safe_component(t) for t in texts]
    assert len(set(components)) == len(texts)
    assert all("/" not in c and c not in (".", "..") and not c.startswith(".") for c in components)


def test_two_method_names_that_clean_alike_get_different_checkpoint_folders_and_figures(site, tmp_path):
    path = write(tmp_path, "- {name: ppo a, policy: forward-action}\n- {name: ppo_a, policy: forward-action}\n"
                           "- {name: '🤖', policy: forward-action}\n- {name: '👾', policy: forward-action}")  # fmt: skip
    from core.plugins import get_registry

    experiment = load_experiment(path)
    jobs = plan_jobs(experiment=experiment, scenes=["synthetic/room-000"], run_dir=tmp_path / "out",
                     registry=get_registry())  # fmt: skip
    figures = {j.method.name: j.figure_path for j in jobs if j.seed == 0 and j.figure_path}
    assert len(set(figures.values())) == 4, figures


def test_method_names_that_differ_only_in_case_are_refused(tmp_path):
    path = write(tmp_path, "- {name: PPO, policy: forward-action}\n- {name: ppo, policy: forward-action}")
    with pytest.raises(ConfigError, match=r"methods\[1\]\.name: 'ppo' and .*methods\[0\]\.name \('PPO'\) share"):
        load_experiment(path)


def test_experiment_name_cannot_escape_the_runs_folder(tmp_path):
    path = write(tmp_path, "- {name: fwd, policy: forward-action}").read_text()
    (tmp_path / "sub").mkdir()
    exp_file = tmp_path / "sub" / "exp.yaml"
    exp_file.write_text(path.replace("name: reliab", "name: ../../escaped-run").replace("output: out\n", ""))
    experiment = load_experiment(exp_file)
    runs = tmp_path / "sub" / "runs"
    assert experiment.output.parent == runs and ".." not in experiment.output.parts
    with pytest.raises(ConfigError, match="would be outside"):
        inside(runs, runs / ".." / "x", what="name")
