"""The PPO loss on a tiny hand-computed case."""

import math

import pytest
import torch

from explore_plugins.learning.ppo import ppo_loss


def test_ppo_loss_hand_computed_clipping_both_sides():
    # ratios: e^0.5 = 1.6487 (clipped to 1.2 for A>0), e^-0.5 = 0.6065 (clipped to 0.8 for A<0), 1.0
    old = torch.zeros(3)
    new = torch.tensor([0.5, -0.5, 0.0])
    adv = torch.tensor([1.0, -2.0, 3.0])
    values = torch.tensor([1.0, 0.0, 2.0])
    returns = torch.tensor([2.0, 1.0, 2.0])
    entropy = torch.tensor([1.0, 0.5, 0.0])
    terms = ppo_loss(
        new_log_probs=new,
        old_log_probs=old,
        advantages=adv,
        values=values,
        old_values=values,
        returns=returns,
        entropy=entropy,
        clip=0.2,
        value_coef=0.5,
        entropy_coef=0.01,
    )
    # surrogate = min(r A, clip(r) A): [1.2*1, min(0.6065*-2, 0.8*-2) = -1.6, 3]
    policy = -(1.2 - 1.6 + 3.0) / 3
    value = 0.5 * (1 + 1 + 0) / 3
    ent = 0.5
    assert float(terms["policy_loss"]) == pytest.approx(policy, rel=1e-6)
    assert float(terms["value_loss"]) == pytest.approx(value, rel=1e-6)
    assert float(terms["entropy"]) == pytest.approx(ent)
    assert float(terms["total"]) == pytest.approx(policy + 0.5 * value - 0.01 * ent, rel=1e-6)
    assert float(terms["clip_fraction"]) == pytest.approx(2 / 3)


def test_ppo_gradient_vanishes_outside_the_clip_region():
    new = torch.tensor([math.log(1.5)], requires_grad=True)  # ratio 1.5 > 1.2 with A > 0: clipped
    terms = ppo_loss(
        new_log_probs=new,
        old_log_probs=torch.zeros(1),
        advantages=torch.ones(1),
        values=torch.zeros(1),
        old_values=torch.zeros(1),
        returns=torch.zeros(1),
        entropy=torch.zeros(1),
        clip=0.2,
        value_coef=0.5,
        entropy_coef=0.0,
    )
    terms["policy_loss"].backward()
    assert new.grad.item() == 0.0
    inside = torch.tensor([0.0], requires_grad=True)
    ppo_loss(
        new_log_probs=inside,
        old_log_probs=torch.zeros(1),
        advantages=torch.ones(1),
        values=torch.zeros(1),
        old_values=torch.zeros(1),
        returns=torch.zeros(1),
        entropy=torch.zeros(1),
        clip=0.2,
        value_coef=0.5,
        entropy_coef=0.0,
    )["policy_loss"].backward()
    assert inside.grad.item() == pytest.approx(-1.0)


def test_clipped_value_loss_takes_the_worse_error():
    terms = ppo_loss(
        new_log_probs=torch.zeros(1),
        old_log_probs=torch.zeros(1),
        advantages=torch.zeros(1),
        values=torch.tensor([1.0]),
        old_values=torch.tensor([0.0]),
        returns=torch.tensor([1.0]),
        entropy=torch.zeros(1),
        clip=0.2,
        value_coef=0.5,
        entropy_coef=0.0,
        clip_value_loss=True,
    )
    # unclipped error 0; clipped value 0.2 -> error 0.64; loss 0.5 * 0.64
    assert float(terms["value_loss"]) == pytest.approx(0.32)
