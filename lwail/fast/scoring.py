"""LWAIL's replay batches scored from cached embeddings, for one seed (`CachedRewards`) and for
the K seeds of the lockstep loop (`SeedRewards`).

The encoder phi is frozen, so phi(s) and phi(s') of a stored transition never change: they are
computed once, when the transition is stored, and kept by buffer position. A transition's
reward changes only when the critic does, so it is kept too, with the critic version that
scored it, and a replay batch re-scores only the transitions the current critic has not seen.
The same numbers as `WassersteinReward.batch_rewards`, which encodes every batch's states,
up to float rounding (tests/test_lwail.py), at a cost bounded by what is sampled.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from lwail.fast.stacked import StackedCritics
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.critic import Critic, pseudo_reward
from lwail.rl.embedding import embed
from lwail.rl.rewards import RewardSource, WassersteinReward
from lwail.rl.td3 import Batch


class CachedRewards:
    """`reward` (whose encoder is frozen) with phi(s), phi(s') and the reward of each of
    `capacity` buffer positions cached. Its critic, schedule and evaluation are `reward`'s."""

    learned = True

    def __init__(
        self, reward: WassersteinReward, capacity: int, score_whole_batch: bool | None = None
    ) -> None:
        """`score_whole_batch` (default: on a GPU): score every sampled pair from the cached
        embeddings, rather than only those the current critic has not scored. The same
        rewards; picking the stale ones costs a host sync per step, which a GPU feels more
        than the small critic's forward pass."""
        if reward.online_encoder is not None:
            raise ValueError("an encoder trained during RL changes its embeddings: no cache")
        self.reward = reward
        self.encoder = reward.encoder
        device = reward.expert_obs.device
        self.score_whole_batch = (
            device.type == "cuda" if score_whole_batch is None else score_whole_batch
        )
        self.phi_obs = torch.zeros(capacity, self.encoder.dim, device=device)
        self.phi_next_obs = torch.zeros(capacity, self.encoder.dim, device=device)
        # each stored transition's reward and the critic version it was scored with
        self.cached_reward = torch.zeros(capacity, device=device)
        self.scored_by = torch.full((capacity,), -1, dtype=torch.long, device=device)

    @property
    def critic(self) -> Critic:
        return self.reward.critic

    @property
    def updates(self) -> int:
        return self.reward.updates

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        self.store_embeddings(index, *embed(self.encoder, torch.cat([obs, next_obs])))

    def store_embeddings(self, index: int, phi_obs: Tensor, phi_next_obs: Tensor) -> None:
        """Cache phi(s), phi(s') (each (d,)) of the transition at buffer position `index`."""
        self.phi_obs[index] = phi_obs
        self.phi_next_obs[index] = phi_next_obs
        self.scored_by[index] = -1

    def batch_rewards(self, batch: Batch) -> Tensor:
        """Only the sampled transitions not yet scored by the current critic are scored: each
        at most once per critic update, whatever the buffer's size."""
        if batch.index is None:
            return self.reward.batch_rewards(batch)
        index = batch.index
        if self.score_whole_batch:
            with torch.no_grad():
                return pseudo_reward(self.critic, self.phi_obs[index], self.phi_next_obs[index])
        stale = index[self.scored_by[index] != self.updates]
        if len(stale):
            with torch.no_grad():
                self.cached_reward[stale] = pseudo_reward(
                    self.critic, self.phi_obs[stale], self.phi_next_obs[stale]
                )
            self.scored_by[stale] = self.updates
        return self.cached_reward[index]

    def pair_rewards(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        return self.reward.pair_rewards(obs, next_obs)

    def after_step(self, step: int, buffer: ReplayBuffer) -> dict[str, float]:
        return self.reward.after_step(step, buffer)

    def evaluation_stats(self, obs: Tensor, next_obs: Tensor) -> dict[str, float]:
        return self.reward.evaluation_stats(obs, next_obs)

    def save(self, out: Path) -> None:
        self.reward.save(out)

    def checkpoint(self, buffer: ReplayBuffer) -> dict[str, Any]:
        """`reward`'s state, and the stored transitions' rewards and the critic versions that
        scored them. Not the embeddings (2 x 256 floats per transition): `restore` recomputes
        them."""
        return {
            **self.reward.checkpoint(buffer),
            "cached_reward": self.cached_reward[: buffer.size].clone(),
            "scored_by": self.scored_by[: buffer.size].clone(),
        }

    def restore(self, state: dict[str, Any], buffer: ReplayBuffer) -> None:
        """`checkpoint`'s state; the embeddings of `buffer`'s transitions recomputed one
        transition at a time, as `observe` first computed them, so that they are the same
        numbers (a larger batch may round differently)."""
        self.reward.restore(state, buffer)
        for i in range(buffer.size):
            self.observe(i, buffer.obs[i : i + 1], buffer.next_obs[i : i + 1])
        self.cached_reward[: buffer.size] = state["cached_reward"]
        self.scored_by[: buffer.size] = state["scored_by"]


class SeedRewards:
    """The reward sources of the loop's K seeds (K = 1 for a plain run), one per seed, each
    seeing only its own seed's transitions and scoring only its own seed's batch.

    Where the K sources cache embeddings with one frozen encoder (LWAIL's seeds all embed with
    the task's phi), the K new transitions of a step are embedded in one forward pass, not K.
    Where they also score whole batches (on a GPU), the K batches are scored in one pass too,
    through the K critics stacked (`StackedCritics`): a handful of kernels per step, not K
    times as many. Both give the same numbers up to float rounding, at the host cost of one
    seed.
    """

    def __init__(self, sources: Sequence[RewardSource]) -> None:
        self.sources = list(sources)
        self.shared_encoder = shared_encoder(self.sources)
        # with a shared encoder every source caches (`shared_encoder`)
        self.caching = [s for s in self.sources if isinstance(s, CachedRewards)]
        self.score_together = (
            self.shared_encoder is not None
            and len(self.caching) > 1
            and all(s.score_whole_batch for s in self.caching)
            and StackedCritics.can_stack([s.critic for s in self.caching])
        )
        self.cached_phi_obs = [s.phi_obs for s in self.caching]
        self.cached_phi_next_obs = [s.phi_next_obs for s in self.caching]
        # the K critics' weights stacked, rebuilt when one of them has updated since
        self.stacked_critics: StackedCritics | None = None
        self.stacked_versions: list[int] = []

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        """Seed k's new transition, rows k of the (K, obs) `obs` and `next_obs`, was stored at
        position `index` of its buffer."""
        if self.shared_encoder is None:
            for k, source in enumerate(self.sources):
                source.observe(index, obs[k : k + 1], next_obs[k : k + 1])
            return
        count = len(self.caching)
        phi = embed(self.shared_encoder, torch.cat([obs, next_obs]))
        for k, source in enumerate(self.caching):
            source.store_embeddings(index, phi[k], phi[count + k])

    def batch_rewards(self, batch: Batch) -> Tensor:
        """(K, B) rewards of a (K, B, ...) batch, row k scored by seed k's source."""
        if self.score_together and batch.index is not None:
            return self._score_together(batch.index)
        return torch.stack([s.batch_rewards(batch.member(k)) for k, s in enumerate(self.sources)])

    def _score_together(self, index: Tensor) -> Tensor:
        """Seed k's current critic on its cached embeddings at row k of the (K, B) `index`."""
        versions = [s.updates for s in self.caching]
        if self.stacked_critics is None or versions != self.stacked_versions:
            self.stacked_critics = StackedCritics([s.critic for s in self.caching])
            self.stacked_versions = versions
        phi_obs, phi_next_obs = (
            torch.stack([cache.index_select(0, i) for cache, i in zip(caches, index, strict=True)])
            for caches in (self.cached_phi_obs, self.cached_phi_next_obs)
        )
        return pseudo_reward(self.stacked_critics, phi_obs, phi_next_obs)


def shared_encoder(sources: Sequence[RewardSource]) -> nn.Module | None:
    """The frozen encoder all `sources` cache embeddings with, if it is one phi (one type, equal
    weights: each seed loads the same file); else None."""
    if not all(isinstance(s, CachedRewards) for s in sources):
        return None
    encoders = [s.encoder for s in sources]  # type: ignore[attr-defined]
    first = encoders[0].state_dict()
    for encoder in encoders[1:]:
        state = encoder.state_dict()
        if type(encoder) is not type(encoders[0]) or state.keys() != first.keys():
            return None
        if not all(torch.equal(state[key], first[key]) for key in first):
            return None
    return encoders[0]
