"""A masked GRU unroll with a hand-written backward pass, for the PPO update's recurrent mini-batches.

``nn.GRU`` on a CPU records every time step's gate arithmetic in the autograd graph, so its
backward replays ~20 small operations and two matrix products per step, each with the engine's
bookkeeping. On the update's short, narrow sequences (50 steps x 4 envs x 256 units) that
bookkeeping, not arithmetic, is most of the time: the GRU's backward alone was ~12 ms of a 57 ms
mini-batch. :func:`gru_sequence` computes exactly ``nn.GRU``'s equations (PyTorch's gate order
r, z, n and its ``b_hn`` inside the reset gate), clearing the state where ``masks`` is 0, and
its backward runs one small matrix product per step; the weight gradients of all steps are then
one matrix product each. The input projection ``x W_ih^T + b_ih`` stays an ordinary autograd
operation over the whole sequence. ``tests/explore_plugins/learning/test_gru_sequence.py``
checks values and every gradient against ``nn.GRU`` in float64.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn
from torch.nn import functional as F


class _MaskedGRU(torch.autograd.Function):
    @staticmethod
    def forward(  # type: ignore[override]
        ctx: Any,
        gates_x: torch.Tensor,
        hidden0: torch.Tensor,
        masks: torch.Tensor,
        weight_hh: torch.Tensor,
        bias_hh: torch.Tensor,
    ) -> torch.Tensor:
        length, batch, three_h = gates_x.shape
        size = three_h // 3
        clears = (masks != 1).any(dim=1).tolist()  # steps where some env's state is multiplied
        outputs = gates_x.new_empty(length, batch, size)
        gates = gates_x.clone()  # becomes r, z, n after their nonlinearities, in place
        gh = gates_x.new_empty(length, batch, three_h)  # W_hh h + b_hh of every step
        # Per-step views made once (indexing inside the loop costs as much as the arithmetic).
        rz_t = gates[..., : 2 * size].unbind(0)
        n_t = gates[..., 2 * size :].unbind(0)
        gh_t, gh_rz_t, gh_n_t = gh.unbind(0), gh[..., : 2 * size].unbind(0), gh[..., 2 * size :].unbind(0)
        out_t, mask_t, weight_t = outputs.unbind(0), masks.unsqueeze(2).unbind(0), weight_hh.t()
        h = hidden0
        for t in range(length):
            h_in = h * mask_t[t] if clears[t] else h
            torch.addmm(bias_hh, h_in, weight_t, out=gh_t[t])
            rz = rz_t[t].add_(gh_rz_t[t]).sigmoid_()
            z = rz[:, size:]
            n = n_t[t].addcmul_(rz[:, :size], gh_n_t[t]).tanh_()
            h = torch.addcmul(n, z, h_in - n, out=out_t[t])  # h' = (1 - z) n + z h_in
        ctx.save_for_backward(hidden0, masks, weight_hh, outputs, gates, gh)
        ctx.clears = clears
        return outputs

    @staticmethod
    def backward(ctx: Any, grad_outputs: torch.Tensor) -> tuple[torch.Tensor | None, ...]:  # type: ignore[override]
        hidden0, masks, weight_hh, outputs, gates, gh = ctx.saved_tensors
        length, batch, size = outputs.shape
        # Everything but the recurrence, for all steps at once: each gate's derivative is the
        # state gradient d_h times a factor known from the forward pass.
        h_in = torch.cat([hidden0.unsqueeze(0), outputs[:-1]]) * masks.unsqueeze(2)
        r, z, n = gates[..., :size], gates[..., size : 2 * size], gates[..., 2 * size :]
        d_n_factor = (1.0 - z) * (1.0 - n * n)  # d n_pre / d h'
        d_r_factor = d_n_factor * gh[..., 2 * size :] * r * (1.0 - r)
        d_z_factor = (h_in - n) * z * (1.0 - z)
        # d(W_hh h + b_hh) = d_h * [d_r, d_z, d_n * r] factors; d(gates_x) the same with d_n.
        factor_h = torch.cat([d_r_factor, d_z_factor, d_n_factor * r], dim=2).view(length, batch, 3, size)
        d_gates_h = gates.new_empty(length, batch, 3, size)
        d_hs = gates.new_empty(length, batch, size)  # d loss / d h' of every step
        d_h = grad_outputs[-1]
        clears = ctx.clears
        grad_t, d_hs_t, z_t, mask_t = grad_outputs.unbind(0), d_hs.unbind(0), z.unbind(0), masks.unsqueeze(2).unbind(0)
        factor_t, d_gates_t = factor_h.unbind(0), d_gates_h.unbind(0)
        for t in reversed(range(length)):
            if t < length - 1:
                d_h = d_h + grad_t[t]
            d_hs_t[t].copy_(d_h)
            torch.mul(factor_t[t], d_h.unsqueeze(1), out=d_gates_t[t])
            d_h = torch.addmm(d_h * z_t[t], d_gates_t[t].view(batch, 3 * size), weight_hh)
            if clears[t]:
                d_h = d_h * mask_t[t]
        factor_x = torch.cat([d_r_factor, d_z_factor, d_n_factor], dim=2).view(length, batch, 3, size)
        d_gates_x = (factor_x * d_hs.unsqueeze(2)).view(length, batch, 3 * size)
        flat_h = d_gates_h.view(length * batch, 3 * size)
        d_weight_hh = flat_h.t() @ h_in.reshape(length * batch, size) if ctx.needs_input_grad[3] else None
        d_bias_hh = flat_h.sum(dim=0) if ctx.needs_input_grad[4] else None
        return d_gates_x, d_h, None, d_weight_hh, d_bias_hh


def gru_sequence(gru: nn.GRU, inputs: torch.Tensor, hidden0: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """Unroll the one-layer ``gru`` over ``inputs`` (L, B, I) from ``hidden0`` (B, H), the state
    multiplied by ``masks[t]`` (L, B) before step ``t`` (0 clears it). Returns the states after
    every step (L, B, H), as ``nn.GRU`` run segment by segment between the clears gives them."""
    if gru.num_layers != 1 or gru.bidirectional or gru.batch_first or not gru.bias:
        raise ValueError("gru_sequence: expects a one-layer, unidirectional, time-major nn.GRU with biases")
    gates_x = F.linear(inputs, gru.weight_ih_l0, gru.bias_ih_l0)
    out: torch.Tensor = _MaskedGRU.apply(gates_x, hidden0, masks.to(inputs.dtype), gru.weight_hh_l0, gru.bias_hh_l0)
    return out
