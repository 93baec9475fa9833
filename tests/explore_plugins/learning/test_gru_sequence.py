"""The hand-written masked GRU unroll against ``nn.GRU`` run segment by segment (float64)."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from explore_plugins.learning.gru_sequence import gru_sequence


def reference(gru: nn.GRU, inputs: torch.Tensor, hidden0: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """``nn.GRU`` one step at a time, the state multiplied by the mask before each step."""
    h = hidden0.unsqueeze(0)
    outputs = []
    for t in range(inputs.shape[0]):
        out, h = gru(inputs[t : t + 1], h * masks[t].view(1, -1, 1))
        outputs.append(out)
    return torch.cat(outputs)


def case(seed: int, *, length: int = 12, batch: int = 3, size: int = 5, inputs: int = 4):
    g = torch.Generator().manual_seed(seed)
    gru = nn.GRU(inputs, size).double()
    with torch.no_grad():
        for p in gru.parameters():
            p.copy_(torch.randn(p.shape, generator=g, dtype=torch.float64) * 0.7)
    x = torch.randn(length, batch, inputs, generator=g, dtype=torch.float64, requires_grad=True)
    h0 = torch.randn(batch, size, generator=g, dtype=torch.float64, requires_grad=True)
    masks = torch.ones(length, batch, dtype=torch.float64)
    masks[0, 0] = 0.0  # a start at the first step, and two in the middle
    masks[4, 1] = 0.0
    masks[7, 2] = 0.0
    weights = torch.randn(length, batch, size, generator=g, dtype=torch.float64)
    return gru, x, h0, masks, weights


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_values_and_every_gradient_match_nn_gru(seed):
    gru, x, h0, masks, weights = case(seed)
    params = [x, h0, *gru.parameters()]
    expected = reference(gru, x, h0, masks)
    expected_grads = torch.autograd.grad((expected * weights).sum(), params)
    got = gru_sequence(gru, x, h0, masks)
    got_grads = torch.autograd.grad((got * weights).sum(), params)
    torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-12)
    names = ["inputs", "hidden0", *(name for name, _ in gru.named_parameters())]
    for name, a, b in zip(names, got_grads, expected_grads):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-10, msg=f"gradient of {name}")


def test_gradcheck():
    gru, x, h0, masks, _ = case(3, length=8, batch=3, size=3, inputs=2)
    assert torch.autograd.gradcheck(lambda x, h0: gru_sequence(gru, x, h0, masks), (x, h0))


def test_a_cleared_state_cuts_the_gradient_to_the_initial_state():
    gru, x, h0, masks, _ = case(4)
    masks[:] = 1.0
    masks[3, :] = 0.0  # every env starts an episode at step 3
    (grad_h0,) = torch.autograd.grad(gru_sequence(gru, x, h0, masks)[3:].sum(), [h0])
    assert torch.count_nonzero(grad_h0) == 0


def test_rejects_a_gru_it_does_not_implement():
    with pytest.raises(ValueError, match="one-layer"):
        gru_sequence(nn.GRU(4, 5, num_layers=2), torch.zeros(3, 2, 4), torch.zeros(2, 5), torch.ones(3, 2))
