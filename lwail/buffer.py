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

    A transition is one row of one (capacity, width) tensor, and `obs`, `actions`, `next_obs`,
    `rewards`, `terminated` and `learned_rewards` are column views of it: storing is one copy
    and sampling one gather, whatever the number of fields. The loop stores and samples at every
    env step, so what it costs the host bounds the rate on a GPU (bench/host_ceiling.py).
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, device: torch.device | str):
        self.capacity, self.device = capacity, torch.device(device)
        self.obs_dim, self.act_dim = obs_dim, act_dim
        # the columns: obs | action | next obs | reward, terminated, learned reward
        self.storage = torch.zeros(
            capacity, 2 * obs_dim + act_dim + 3, dtype=torch.float32, device=self.device
        )
        (
            self.obs,
            self.actions,
            self.next_obs,
            self.rewards,
            self.terminated,
            self.learned_rewards,
        ) = self._columns(self.storage)
        self.size = 0
        self.position = 0
        self.added = 0

    def _columns(self, rows: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]:
        """The fields of (N, width) rows, as views."""
        o, a = self.obs_dim, self.act_dim
        obs, actions, next_obs, scalars = rows.split([o, a, o, 3], dim=1)
        rewards, terminated, learned_rewards = scalars.unbind(1)
        return obs, actions, next_obs, rewards, terminated, learned_rewards

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: float,
        next_obs: np.ndarray,
        term: bool,
    ) -> tuple[Tensor, Tensor]:
        """Store one transition at `self.position` (read it first to index a cache). It
        travels to the device in one copy; returns its (obs,) state and next state there, as
        views of the stored row."""
        i = self.position
        # the learned reward is 0 until a learner on the eager path scores it
        row = np.concatenate([obs, action, next_obs, [reward, float(term), 0.0]], dtype=np.float32)
        self.storage[i] = to_device(row, self.device)
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.added += 1
        return self.obs[i], self.next_obs[i]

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
        obs, actions, next_obs, env_rewards, terminated, stored = self._columns(self.storage[index])
        if reward_fn is not None:
            with torch.no_grad():
                rewards = reward_fn(obs, next_obs)
        else:
            rewards = stored if learned else env_rewards
        return Batch(obs, actions, rewards, next_obs, terminated, index)

    def relabel(self, reward_fn: RewardFn, chunk: int = 65536) -> None:
        """Recompute every stored transition's learned reward (the straightforward path)."""
        with torch.no_grad():
            for start in range(0, self.size, chunk):
                stop = min(start + chunk, self.size)
                self.learned_rewards[start:stop] = reward_fn(
                    self.obs[start:stop], self.next_obs[start:stop]
                )
