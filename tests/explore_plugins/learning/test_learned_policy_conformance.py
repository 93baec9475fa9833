"""The learned policies pass the policy conformance checks with a real checkpoint, and every
learning plugin is registered under its id."""

import tempfile
from pathlib import Path

import torch

from core.plugins import get_registry
from core.testing import parametrize_with_checks
from explore_plugins.learning.checkpoint import save_checkpoint
from explore_plugins.learning.imitation import ImitationTrainer
from explore_plugins.learning.learned_policy import ImitationObjectsPolicy, LearnedPolicy
from explore_plugins.learning.policy_net import ExplorationPolicyNet, PolicyNetConfig, architecture_signature
from explore_plugins.learning.ppo import PPOTrainer


def _checkpoint(*, algorithm: str, expert: str | None) -> str:
    """An untrained network saved as a trainer would (collection-time: parametrize needs a path)."""
    torch.manual_seed(0)
    net = ExplorationPolicyNet(config=PolicyNetConfig(feature_dim=16, fused_dim=32, hidden_dim=32, head_dim=16))
    folder = Path(tempfile.mkdtemp(prefix="explore-learned-"))
    payload = {
        "algorithm": algorithm,
        "model": net.state_dict(),
        "architecture": architecture_signature(net),
        "trainer_state": {"expert": expert},
    }
    return str(save_checkpoint(path=folder / "ckpt-000001.pt", payload=payload))


PPO_CKPT = _checkpoint(algorithm="ppo", expert=None)
IMITATION_CKPT = _checkpoint(algorithm="imitation", expert="oracle-objects")


@parametrize_with_checks(
    [
        (LearnedPolicy, {"checkpoint": PPO_CKPT}),
        (ImitationObjectsPolicy, {"checkpoint": IMITATION_CKPT, "greedy": True}),
    ]
)
def test_conformance(plugin, check):
    check(plugin)


def test_learning_plugins_are_registered():
    registry = get_registry()
    assert registry.get("trainer", "ppo") is PPOTrainer
    assert registry.get("trainer", "imitation") is ImitationTrainer
    for pid in ("learned", "imitation-random", "imitation-landmarks", "imitation-objects"):
        assert issubclass(registry.get("policy", pid), LearnedPolicy)
