"""Every built-in plugin, as the registry finds it through the project's entry points, passes the
conformance checks of its kind — the same checks a third-party author runs with
``parametrize_with_checks`` or ``explore check``. Test ids read ``<plugin id>-<check>``."""

import tempfile
from pathlib import Path

import torch

from core.plugins import get_registry
from core.testing import CheckTarget, parametrize_with_checks
from explore_plugins.learning.checkpoint import save_checkpoint
from explore_plugins.learning.policy_net import ExplorationPolicyNet, PolicyNetConfig, architecture_signature

_TMP = Path(tempfile.mkdtemp(prefix="explore-conformance-"))


def _untrained_checkpoint(*, policy_id: str) -> str:
    """A small untrained network saved as a trainer would (learned policies need a checkpoint)."""
    torch.manual_seed(0)
    net = ExplorationPolicyNet(config=PolicyNetConfig(feature_dim=16, fused_dim=32, hidden_dim=32, head_dim=16))
    expert = policy_id.replace("imitation-", "oracle-") if policy_id.startswith("imitation-") else None
    payload = {
        "algorithm": "imitation" if expert else "ppo",
        "model": net.state_dict(),
        "architecture": architecture_signature(net),
        "trainer_state": {"expert": expert},
    }
    return str(save_checkpoint(path=_TMP / policy_id / "ckpt-000001.pt", payload=payload))


def _untrained_task_models() -> dict[str, str]:
    """Checkpoints of the task models, trained for one step in the synthetic room (the
    reconstruction reward and the learned tasks need one)."""
    from explore_plugins.tasks.testing import tiny_task_models

    return tiny_task_models(root=_TMP / "task-models")


def _target(entry) -> CheckTarget:
    options = {}
    if entry.kind in ("reward", "task") and "checkpoint" in entry.cls.__init__.__code__.co_varnames:
        models = _untrained_task_models()
        options = {"checkpoint": models["view-localization" if entry.id == "view-localization" else "reconstruction"]}
    if entry.kind == "policy" and "checkpoint" in entry.cls.__init__.__code__.co_varnames:
        options = {"checkpoint": _untrained_checkpoint(policy_id=entry.id)}
    if entry.kind == "backend" and entry.id == "graph":
        options = {"cache_dir": str(_TMP / "graph-cache")}
    if entry.kind == "task" and entry.id == "pointnav":
        options = {"cache_dir": str(_TMP / "pointnav-goals"), "goals": 1}
    return CheckTarget(cls=entry.cls, options=options)


BUILTINS = [e for e in get_registry().entries(resolve=True) if e.distribution == "explore-bench"]


def test_every_built_in_plugin_loaded():
    broken = [(e.id or e.plugin, e.error) for e in BUILTINS if e.status != "ok"]
    assert broken == []
    kinds = {e.kind for e in BUILTINS}
    assert {"backend", "reward", "policy", "trainer", "metric", "noise"} <= kinds


@parametrize_with_checks([_target(e) for e in BUILTINS if e.status == "ok"])
def test_builtin_conformance(plugin, check):
    check(plugin)
