"""Rollout storage shared by the PPO and imitation trainers: buffers, GAE and recurrent batches.

A rollout holds ``T`` steps of ``N`` parallel envs. Index conventions (CleanRL's, made explicit):
``obs[t]`` is what the policy saw before acting at step ``t``; ``masks[t]`` is 0 when ``obs[t]``
starts a new episode (the GRU state is cleared there); ``dones[t]`` is 1 when the action at step
``t`` ended an episode. ``hidden[t]`` is the GRU state *before* step ``t`` and ``features[t]``
the state *after* it (what curiosity reads). Exploration episodes end only at the step budget; we
treat that end as terminal (no bootstrap across it), as the reference implementation does.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from core.errors import ConfigError

POLICY_KEYS = ("rgb", "fine_map", "coarse_map", "collision")


def compute_gae(
    *,
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float,
    gae_lambda: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation over (T, N) tensors; returns (advantages, returns).

    ``next_value`` (N,) is the critic's value of the observation after the last step; ``dones[t]``
    cuts both the bootstrap and the advantage recursion at episode ends.
    """
    steps = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(steps)):
        following = next_value if t == steps - 1 else values[t + 1]
        nonterminal = 1.0 - dones[t]
        delta = rewards[t] + gamma * following * nonterminal - values[t]
        last = delta + gamma * gae_lambda * nonterminal * last
        advantages[t] = last
    return advantages, advantages + values


@dataclass
class MiniBatch:
    """A recurrent mini-batch: (L, B, ...) sequences with the GRU state at their start."""

    obs: dict[str, torch.Tensor]
    hidden0: torch.Tensor
    masks: torch.Tensor
    actions: torch.Tensor
    old_log_probs: torch.Tensor
    old_values: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor
    expert_actions: torch.Tensor
    expert_executed: torch.Tensor  # 1.0 where the executed action was the expert's (imitation)
    images: dict[str, torch.Tensor] | None = None
    """(L, B, C, H', W') prepared images (the network's ``prepare_images``) where the rollout kept
    them; ``obs`` then holds only the non-image keys."""


class RolloutStorage:
    """Fixed-size (T, N) buffers of one rollout, filled step by step, then batched for updates."""

    def __init__(
        self,
        *,
        steps: int,
        num_envs: int,
        obs_shapes: dict[str, tuple[int, ...]],
        hidden_dim: int,
    ) -> None:
        self.steps, self.num_envs = steps, num_envs
        self.obs = {
            key: torch.zeros((steps + 1, num_envs, *shape), dtype=torch.uint8)
            for key, shape in obs_shapes.items()
            if key != "collision"
        }
        self.obs["collision"] = torch.zeros((steps + 1, num_envs), dtype=torch.long)
        self.obs["prev_action"] = torch.zeros((steps + 1, num_envs), dtype=torch.long)
        self.hidden = torch.zeros(steps + 1, num_envs, hidden_dim)
        self.features = torch.zeros(steps, num_envs, hidden_dim)
        self.masks = torch.zeros(steps + 1, num_envs)
        self.actions = torch.zeros(steps, num_envs, dtype=torch.long)
        self.expert_actions = torch.full((steps, num_envs), -1, dtype=torch.long)
        self.expert_executed = torch.zeros(steps, num_envs)
        self.log_probs = torch.zeros(steps, num_envs)
        self.values = torch.zeros(steps, num_envs)
        self.rewards = torch.zeros(steps, num_envs)
        self.dones = torch.zeros(steps, num_envs)
        self.advantages = torch.zeros(steps, num_envs)
        self.returns = torch.zeros(steps, num_envs)
        # The network's prepared images of obs[t] (float, pooled), kept by the rollout's forward so
        # the update's epochs reuse them; allocated at the first put_images (shapes from the net).
        self.images: dict[str, torch.Tensor] | None = None
        self.step = 0

    def put_images(self, *, t: int, images: dict[str, torch.Tensor]) -> None:
        """Keep the prepared images of ``obs[t]`` (all or none of the slots a rollout uses)."""
        if self.images is None:  # (T+1, N, C, H, W) views of channels-last buffers, as the net makes them
            self.images = {
                key: torch.zeros(
                    (self.steps + 1, self.num_envs, *value.shape[2:], value.shape[1]), dtype=value.dtype
                ).permute(0, 1, 4, 2, 3)
                for key, value in images.items()
            }
        for key, value in images.items():
            self.images[key][t].copy_(value)

    def share_memory_(self) -> RolloutStorage:
        """Move every buffer to shared memory in place, so that a forked rollout process
        (``overlap_in: process``) fills what the learner reads. The prepared images must be
        allocated first (one :meth:`put_images`): buffers created later would be private."""
        if self.images is None:
            raise RuntimeError("RolloutStorage.share_memory_: put_images once first (the image buffers)")
        tensors = [*self.obs.values(), *self.images.values()]
        tensors += [self.hidden, self.features, self.masks, self.actions, self.expert_actions]
        tensors += [self.expert_executed, self.log_probs, self.values, self.rewards, self.dones]
        for tensor in tensors:
            tensor.share_memory_()
        return self

    def set_first(self, *, obs: dict[str, torch.Tensor], hidden: torch.Tensor, masks: torch.Tensor) -> None:
        """Seed slot 0 with the observation / state the next rollout starts from."""
        for key, value in obs.items():
            self.obs[key][0].copy_(value)
        self.hidden[0].copy_(hidden)
        self.masks[0].copy_(masks)
        self.step = 0

    def carry_over(self, *, into: RolloutStorage | None = None) -> None:
        """Start the next rollout (in ``into``, default this storage) where this one ended:
        observation, GRU state, mask and prepared images of the last slot go to slot 0."""
        target = self if into is None else into
        obs, hidden, masks = self.last()
        if target is self:  # slot T is read while slot 0 is written: copy first
            obs, hidden, masks = {k: v.clone() for k, v in obs.items()}, hidden.clone(), masks.clone()
        target.set_first(obs=obs, hidden=hidden, masks=masks)
        if self.images is not None:
            target.put_images(t=0, images={k: v[self.step] for k, v in self.images.items()})

    def insert(
        self,
        *,
        next_obs: dict[str, torch.Tensor],
        features: torch.Tensor,
        next_masks: torch.Tensor,
        actions: torch.Tensor,
        log_probs: torch.Tensor,
        values: torch.Tensor,
        rewards: torch.Tensor,
        dones: torch.Tensor,
        expert_actions: torch.Tensor | None = None,
        expert_executed: torch.Tensor | None = None,
    ) -> None:
        t = self.step
        for key, value in next_obs.items():
            self.obs[key][t + 1].copy_(value)
        self.features[t].copy_(features)
        self.hidden[t + 1].copy_(features)
        self.masks[t + 1].copy_(next_masks)
        self.actions[t].copy_(actions)
        self.log_probs[t].copy_(log_probs)
        self.values[t].copy_(values)
        self.rewards[t].copy_(rewards)
        self.dones[t].copy_(dones)
        if expert_actions is not None:
            self.expert_actions[t].copy_(expert_actions)
        if expert_executed is not None:
            self.expert_executed[t].copy_(expert_executed)
        self.step = t + 1

    def last(self) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor]:
        """(obs, hidden, masks) after the last step: bootstrap input and next rollout's start."""
        t = self.step
        return {k: v[t] for k, v in self.obs.items()}, self.hidden[t], self.masks[t]

    def finish(self, *, next_value: torch.Tensor, gamma: float, gae_lambda: float) -> None:
        self.advantages, self.returns = compute_gae(
            rewards=self.rewards,
            values=self.values,
            dones=self.dones,
            next_value=next_value,
            gamma=gamma,
            gae_lambda=gae_lambda,
        )

    def mini_batches(
        self, *, num_mini_batch: int, chunk_length: int, generator: torch.Generator
    ) -> Iterator[MiniBatch]:
        """Shuffle (env, time-chunk) sequences into ``num_mini_batch`` recurrent mini-batches.

        Each sequence starts from the GRU state stored at its first step, so chunks shorter than
        the rollout are truncated back-propagation through time (paper Appendix C: truncation 50 / 100).
        """
        if self.steps % chunk_length != 0:
            raise ConfigError(
                f"trainer options: rollout_length {self.steps} must be a multiple of chunk_length {chunk_length}"
            )
        starts = [(n, t0) for n in range(self.num_envs) for t0 in range(0, self.steps, chunk_length)]
        if num_mini_batch > len(starts):
            raise ConfigError(
                f"trainer options: num_mini_batch {num_mini_batch} exceeds the {len(starts)} sequences "
                f"(num_envs x rollout_length / chunk_length); lower it or shorten chunk_length"
            )
        order = torch.randperm(len(starts), generator=generator).tolist()
        for group in np.array_split(np.array(order), num_mini_batch):
            envs = torch.tensor([starts[i][0] for i in group])
            t0s = torch.tensor([starts[i][1] for i in group])
            time = t0s.unsqueeze(0) + torch.arange(chunk_length).unsqueeze(1)  # (L, B)
            env_idx = envs.unsqueeze(0).expand_as(time)

            def take(x: torch.Tensor, time=time, env_idx=env_idx, envs=envs) -> torch.Tensor:
                if chunk_length == self.steps:  # whole sequences: one gather of env columns
                    if x.dim() == 5:  # images: gather on their channels-last layout and keep it
                        return x.movedim(2, -1)[: self.steps].index_select(1, envs).movedim(-1, 2)
                    return x[: self.steps].index_select(1, envs)
                return x[time, env_idx]

            images = None if self.images is None else {k: take(v) for k, v in self.images.items()}
            yield MiniBatch(
                obs={k: take(v) for k, v in self.obs.items() if images is None or k not in images},
                images=images,
                hidden0=self.hidden[t0s, envs],
                masks=take(self.masks),
                actions=take(self.actions),
                old_log_probs=take(self.log_probs),
                old_values=take(self.values),
                advantages=take(self.advantages),
                returns=take(self.returns),
                expert_actions=take(self.expert_actions),
                expert_executed=take(self.expert_executed),
            )


def obs_to_tensors(*, obs: dict[str, np.ndarray], prev_action: np.ndarray) -> dict[str, torch.Tensor]:
    """Batched env observations (numpy, from a vector env) to the network's input tensors."""
    out = {key: torch.from_numpy(np.ascontiguousarray(obs[key])) for key in ("rgb", "fine_map", "coarse_map")}
    out["collision"] = torch.as_tensor(np.asarray(obs["collision"]).reshape(-1), dtype=torch.long)
    out["prev_action"] = torch.as_tensor(prev_action, dtype=torch.long)
    return out
