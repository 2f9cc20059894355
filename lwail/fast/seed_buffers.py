"""K seeds' replay buffers as one tensor (`SeedBuffers`), for the lockstep loop
(`lwail.training.loop`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from lwail.rl.buffer import ReplayBuffer, columns, row_width, to_device, transition_rows
from lwail.rl.td3 import Batch


class SeedBuffers:
    """K seeds' replay buffers of one shape as one (K, capacity, width) tensor: `buffers[k]` is
    seed k's `ReplayBuffer`, over slice k.

    The loop adds one transition to every seed at every step, so the K positions stay equal:
    storing the K transitions is one copy and one write, and sampling every seed's batch one
    gather, whose (K, B, ...) fields go to the stacked update as they are. On a GPU each op
    saved is a launch the host no longer pays per step (bench/host_ceiling.py).
    """

    def __init__(
        self, count: int, obs_dim: int, act_dim: int, capacity: int, device: torch.device | str
    ) -> None:
        self.device = torch.device(device)
        self.obs_dim, self.act_dim = obs_dim, act_dim
        width = row_width(obs_dim, act_dim)
        self.storage = torch.zeros(count, capacity, width, dtype=torch.float32, device=self.device)
        self.buffers = [
            ReplayBuffer(obs_dim, act_dim, capacity, device, storage=self.storage[k])
            for k in range(count)
        ]
        # seed k's row i is row k * capacity + i of the flattened storage
        self.flat_storage = self.storage.view(count * capacity, -1)
        self.seed_offsets = torch.arange(count, device=self.device)[:, None] * capacity
        self.obs, _, self.next_obs, _, _ = columns(self.storage, obs_dim, act_dim)

    @property
    def position(self) -> int:
        """Where the next K transitions go (every seed's position)."""
        return self.buffers[0].position

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: Sequence[bool],
    ) -> tuple[Tensor, Tensor]:
        """Store seed k's transition, row k of each (K, ...) argument, in buffer k; returns the
        (K, obs) states and next states on the device, as views of the stored rows."""
        i = self.position
        rows = transition_rows(obs, actions, rewards, next_obs, terminated)
        self.storage[:, i] = to_device(rows, self.device)
        for buffer in self.buffers:
            buffer.advance()
        return self.obs[:, i], self.next_obs[:, i]

    def sample(self, batch_size: int, generators: Sequence[torch.Generator]) -> Batch:
        """Seed k's uniform sample of its buffer, drawn with `generators[k]` as its buffer's
        `sample` draws it, as row k of a (K, B, ...) batch, with the env's rewards."""
        size = self.buffers[0].size
        index = torch.stack(
            [
                torch.randint(0, size, (batch_size,), generator=g, device=self.device)
                for g in generators
            ]
        )
        # index_select: less host time per call than advanced indexing
        rows = self.flat_storage.index_select(0, (index + self.seed_offsets).view(-1))
        obs, actions, next_obs, rewards, terminated = columns(
            rows.view(*index.shape, -1), self.obs_dim, self.act_dim
        )
        return Batch(obs, actions, rewards, next_obs, terminated, index)
