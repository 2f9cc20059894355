"""The replay buffer, preallocated tensors on the training device."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from lwail.td3 import Batch


def to_device(array: np.ndarray, device: torch.device) -> Tensor:
    """A float32 host array on `device`. On a GPU the copy goes through pinned memory and does
    not wait for the kernels already queued (a copy from pageable memory would)."""
    tensor = torch.from_numpy(np.ascontiguousarray(array, dtype=np.float32))
    if device.type == "cuda":
        return tensor.pin_memory().to(device, non_blocking=True)
    return tensor.to(device)


class ReplayBuffer:
    """A ring buffer of (s, a, r, s', terminated).

    `rewards` holds the env's true reward. A learner on a learned reward scores each sampled
    batch with the current reward model (`lwail.rewards`): the same numbers as relabelling the
    whole buffer after every reward update, since the reward is a pure function of (s, s')
    between updates, at a cost that does not grow with the buffer.

    A transition is one row of one (capacity, width) tensor, and `obs`, `actions`, `next_obs`,
    `rewards` and `terminated` are column views of it: storing is one copy
    and sampling one gather, whatever the number of fields. The loop stores and samples at every
    env step, so what it costs the host bounds the rate on a GPU (bench/host_ceiling.py).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        capacity: int,
        device: torch.device | str,
        storage: Tensor | None = None,
    ):
        """`storage`: the (capacity, width) tensor to keep the rows in (seed k's slice of
        `SeedBuffers`); by default a fresh one."""
        self.capacity, self.device = capacity, torch.device(device)
        self.obs_dim, self.act_dim = obs_dim, act_dim
        shape = (capacity, row_width(obs_dim, act_dim))
        if storage is None:
            storage = torch.zeros(shape, dtype=torch.float32, device=self.device)
        assert storage.shape == shape, (storage.shape, shape)
        self.storage = storage
        (
            self.obs,
            self.actions,
            self.next_obs,
            self.rewards,
            self.terminated,
        ) = columns(self.storage, obs_dim, act_dim)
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
        travels to the device in one copy; returns its (obs,) state and next state there, as
        views of the stored row."""
        i = self.position
        row = transition_rows(obs[None], action[None], np.array([reward]), next_obs[None], [term])
        self.storage[i] = to_device(row[0], self.device)
        self.advance()
        return self.obs[i], self.next_obs[i]

    def advance(self) -> None:
        """Count the row just written at `self.position` as stored."""
        self.position = (self.position + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.added += 1

    def state_dict(self) -> dict[str, Tensor | int]:
        """The filled rows (a copy: saving a view would save the whole storage) and counters."""
        return {
            "rows": self.storage[: self.size].clone(),
            "position": self.position,
            "size": self.size,
            "added": self.added,
        }

    def load_state_dict(self, state: dict[str, Tensor | int]) -> None:
        self.size, self.position, self.added = state["size"], state["position"], state["added"]
        self.storage[: self.size] = state["rows"]  # type: ignore[misc]

    def recent(self, count: int) -> tuple[Tensor, Tensor]:
        """The last `count` added (s, s') pairs, oldest first."""
        index = (torch.arange(self.position - count, self.position, device=self.device)) % (
            self.capacity
        )
        return self.obs[index], self.next_obs[index]

    def sample(self, batch_size: int, generator: torch.Generator) -> Batch:
        """A uniform sample with the env's rewards."""
        index = torch.randint(0, self.size, (batch_size,), generator=generator, device=self.device)
        obs, actions, next_obs, rewards, terminated = columns(
            self.storage.index_select(0, index), self.obs_dim, self.act_dim
        )
        return Batch(obs, actions, rewards, next_obs, terminated, index)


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


def row_width(obs_dim: int, act_dim: int) -> int:
    """A stored transition's width; its columns: obs | action | next obs | reward, terminated."""
    return 2 * obs_dim + act_dim + 2


def columns(
    rows: Tensor, obs_dim: int, act_dim: int
) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """The fields of (..., width) rows, as views: obs, actions, next obs, env rewards,
    terminated."""
    obs, actions, next_obs, scalars = rows.split([obs_dim, act_dim, obs_dim, 2], dim=-1)
    rewards, terminated = scalars.unbind(-1)
    return obs, actions, next_obs, rewards, terminated


def transition_rows(
    obs: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    next_obs: np.ndarray,
    terminated: Sequence[bool],
) -> np.ndarray:
    """(N, width) float32 rows of N transitions."""
    flags = np.asarray(terminated)[:, None]
    return np.concatenate(
        [obs, actions, next_obs, rewards[:, None], flags], axis=1, dtype=np.float32
    )
