"""The replay buffer, preallocated tensors on the training device."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from lwail.rl.td3 import Batch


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
    batch with the current reward model (`lwail.rl.rewards`): the same numbers as relabelling the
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
