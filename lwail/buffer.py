"""The replay buffer, preallocated tensors on the training device."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from lwail.td3 import Batch

RewardFn = Callable[[Tensor, Tensor], Tensor]
"""(B, obs) states, (B, obs) next states -> (B,) rewards: how a learner scores a transition."""


class ReplayBuffer:
    """A ring buffer of (s, a, r, s', terminated).

    `rewards` holds the env's true reward. A learner on a learned reward samples with
    `reward_fn`, which scores the sampled pairs with the current reward model: the same numbers
    as relabelling the whole buffer after every reward update (`relabel`), since the reward is
    a pure function of (s, s') between updates, at a cost that does not grow with the buffer.
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, device: torch.device | str):
        self.capacity, self.device = capacity, torch.device(device)
        zeros = lambda *shape: torch.zeros(shape, dtype=torch.float32, device=self.device)  # noqa: E731
        self.obs = zeros(capacity, obs_dim)
        self.actions = zeros(capacity, act_dim)
        self.rewards = zeros(capacity)
        self.next_obs = zeros(capacity, obs_dim)
        self.terminated = zeros(capacity)
        self.learned_rewards = zeros(capacity)
        self.size = 0
        self.position = 0
        self.added = 0

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: float,
        next_obs: np.ndarray,
        term: bool,
        learned_reward: float = 0.0,
    ) -> None:
        """Store one transition at `self.position` (read it first to index a cache);
        `learned_reward` is its reward at collection time, if any."""
        i = self.position
        self.obs[i] = torch.as_tensor(obs, dtype=torch.float32)
        self.actions[i] = torch.as_tensor(action, dtype=torch.float32)
        self.rewards[i] = float(reward)
        self.next_obs[i] = torch.as_tensor(next_obs, dtype=torch.float32)
        self.terminated[i] = float(term)
        self.learned_rewards[i] = learned_reward
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.added += 1

    def recent(self, count: int) -> tuple[Tensor, Tensor]:
        """The last `count` added (s, s') pairs, oldest first."""
        index = (torch.arange(self.position - count, self.position, device=self.device)) % (
            self.capacity
        )
        return self.obs[index], self.next_obs[index]

    def sample(
        self,
        batch_size: int,
        generator: torch.Generator,
        reward_fn: RewardFn | None = None,
        learned: bool = False,
    ) -> Batch:
        """A uniform sample, its rewards from `reward_fn` if given, else the stored learned
        rewards (`learned=True`) or the env's."""
        index = torch.randint(0, self.size, (batch_size,), generator=generator, device=self.device)
        obs, next_obs = self.obs[index], self.next_obs[index]
        if reward_fn is not None:
            with torch.no_grad():
                rewards = reward_fn(obs, next_obs)
        elif learned:
            rewards = self.learned_rewards[index]
        else:
            rewards = self.rewards[index]
        return Batch(obs, self.actions[index], rewards, next_obs, self.terminated[index], index)

    def relabel(self, reward_fn: RewardFn, chunk: int = 65536) -> None:
        """Recompute every stored transition's learned reward (the straightforward path)."""
        with torch.no_grad():
            for start in range(0, self.size, chunk):
                stop = min(start + chunk, self.size)
                self.learned_rewards[start:stop] = reward_fn(
                    self.obs[start:stop], self.next_obs[start:stop]
                )
