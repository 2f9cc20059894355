"""The replay buffer, preallocated tensors on the training device."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from lwail.td3 import Batch

RewardFn = Callable[[Tensor, Tensor], Tensor]
"""(B, obs) states, (B, obs) next states -> (B,) rewards: how a learner scores a transition."""


def to_device(array: np.ndarray, device: torch.device) -> Tensor:
    """A float32 host array on `device`. On a GPU the copy goes through pinned memory and does
    not wait for the kernels already queued (a copy from pageable memory would)."""
    tensor = torch.from_numpy(np.ascontiguousarray(array, dtype=np.float32))
    if device.type == "cuda":
        return tensor.pin_memory().to(device, non_blocking=True)
    return tensor.to(device)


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
    ) -> tuple[Tensor, Tensor]:
        """Store one transition at `self.position` (read it first to index a cache). It
        travels to the device in one copy; returns its (obs,) state and next state there."""
        i, o, a = self.position, self.obs.shape[1], self.actions.shape[1]
        row = to_device(
            np.concatenate([obs, action, next_obs, [reward, float(term), 0.0]], dtype=np.float32),
            self.device,
        )
        self.obs[i] = row[:o]
        self.actions[i] = row[o : o + a]
        self.next_obs[i] = row[o + a : 2 * o + a]
        # the learned reward is 0 until a learner on the eager path scores it
        self.rewards[i], self.terminated[i], self.learned_rewards[i] = row[2 * o + a :]
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.added += 1
        return row[:o], row[o + a : 2 * o + a]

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
