"""Where a TD3 learner's reward comes from: the env's, its sigmoid, or LWAIL's critic.

The off-policy loop (`lwail.trainer`) is the same for all three; only this object differs. A
reward source scores sampled batches, runs its own update schedule after each env step, and
reports the per-step pseudo-reward at evaluation (Figures 8 and 9).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from torch import Tensor, nn

from lwail.buffer import ReplayBuffer
from lwail.config import CriticConfig
from lwail.contrastive import CURLEncoder
from lwail.critic import Critic, StackedCritics, critic_loss, pseudo_reward
from lwail.encoders import embed
from lwail.io import write_with
from lwail.td3 import Batch


class RewardSource(Protocol):
    learned: bool
    """True when the reward is a learned function of (s, s') that changes during training."""

    def batch_rewards(self, batch: Batch) -> Tensor:
        """(B,) rewards for a replay batch, whose `rewards` field holds the env's."""
        ...

    def pair_rewards(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        """(B,) learned rewards of (s, s') pairs (only for `learned` sources)."""
        ...

    def after_step(self, step: int, buffer: ReplayBuffer) -> dict[str, float]:
        """Run the source's scheduled updates after env step `step`; {} if none ran."""
        ...

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        """A transition (1, obs) -> (1, obs) was stored at buffer position `index`."""
        ...

    def evaluation_stats(self, obs: Tensor, next_obs: Tensor) -> dict[str, float]:
        """Mean per-step learned reward over evaluation pairs, with and without the sigmoid."""
        ...

    def checkpoint(self, buffer: ReplayBuffer) -> dict[str, Any]:
        """The source's state for a checkpoint (`lwail.checkpoint`), `buffer` the one it sees."""
        ...

    def restore(self, state: dict[str, Any], buffer: ReplayBuffer) -> None:
        """Go on from `checkpoint`'s state, `buffer` already restored."""
        ...

    def save(self, out: Path) -> None:
        """At the end of the run, write into its folder what the report reads of the reward
        (LWAIL: the critic); nothing for the env's reward."""
        ...


class EnvReward:
    """TD3 on the true reward (Table 10, first row)."""

    learned = False

    def batch_rewards(self, batch: Batch) -> Tensor:
        return batch.rewards

    def pair_rewards(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        raise TypeError("the env reward is not a function of (s, s')")

    def after_step(self, step: int, buffer: ReplayBuffer) -> dict[str, float]:
        return {}

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        pass

    def evaluation_stats(self, obs: Tensor, next_obs: Tensor) -> dict[str, float]:
        return {}

    def checkpoint(self, buffer: ReplayBuffer) -> dict[str, Any]:
        return {}

    def restore(self, state: dict[str, Any], buffer: ReplayBuffer) -> None:
        pass

    def save(self, out: Path) -> None:
        pass


class SigmoidEnvReward(EnvReward):
    """TD3 on sigmoid(true reward) (Table 10, second row): the squashing alone, no critic."""

    def batch_rewards(self, batch: Batch) -> Tensor:
        return torch.sigmoid(batch.rewards)


class WassersteinReward:
    """LWAIL's reward: sigmoid(-f(phi(s), phi(s'))) with f trained against the expert's pairs.

    Schedule (docs/algorithm.md, step 2): at `learning_starts` the critic pretrains for
    `pretrain_steps` full-batch steps on the transitions so far (uniform random actions);
    then every `update_every` steps it takes `update_steps` full-batch steps on exactly the
    `update_every` pairs gathered since, against as many expert pairs.

    With `cache_capacity`, the frozen encoder's phi(s) and phi(s') of every stored transition
    are kept by buffer position (`observe`), and so is its reward with the critic version that
    scored it: a replay batch re-scores only the transitions the current critic has not seen.
    The same numbers as relabelling the whole buffer after every critic update, at a cost
    bounded by what is sampled, not by the buffer's size. Only for frozen encoders.
    """

    learned = True

    def __init__(
        self,
        *,
        encoder: nn.Module,
        config: CriticConfig,
        expert_obs: np.ndarray,
        expert_next_obs: np.ndarray,
        learning_starts: int,
        device: torch.device | str,
        generator: torch.Generator,
        cache_capacity: int | None = None,
        score_whole_batch: bool | None = None,
    ) -> None:
        """`score_whole_batch` (default: on a GPU): score every sampled pair from the cached
        embeddings, rather than only those the current critic has not scored. The same
        rewards; picking the stale ones costs a host sync per step, which a GPU feels more
        than the small critic's forward pass."""
        self.encoder = encoder
        self.score_whole_batch = (
            torch.device(device).type == "cuda" if score_whole_batch is None else score_whole_batch
        )
        self.config = config
        self.learning_starts = learning_starts
        self.generator = generator
        self.critic = Critic(encoder.dim, config.hidden, config.input_form).to(device)
        self.optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.lr)
        self.expert_obs = torch.as_tensor(expert_obs, dtype=torch.float32, device=device)
        self.expert_next_obs = torch.as_tensor(expert_next_obs, dtype=torch.float32, device=device)
        self.updates = 0
        self.phi_obs: Tensor | None = None
        self.phi_next_obs: Tensor | None = None
        # An encoder trained during RL (CURL) is re-applied at every scoring: no cache.
        self.online_encoder = encoder if isinstance(encoder, CURLEncoder) else None
        self.online_stats: list[dict[str, float]] = []
        if cache_capacity and self.online_encoder is None:
            self.phi_obs = torch.zeros(cache_capacity, encoder.dim, device=device)
            self.phi_next_obs = torch.zeros(cache_capacity, encoder.dim, device=device)
            # each stored transition's reward and the critic version it was scored with
            self.cached_reward = torch.zeros(cache_capacity, device=device)
            self.scored_by = torch.full((cache_capacity,), -1, dtype=torch.long, device=device)

    @property
    def caches_embeddings(self) -> bool:
        return self.phi_obs is not None

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        if self.caches_embeddings:
            self.store_embeddings(index, *embed(self.encoder, torch.cat([obs, next_obs])))

    def store_embeddings(self, index: int, phi_obs: Tensor, phi_next_obs: Tensor) -> None:
        """Cache phi(s), phi(s') (each (d,)) of the transition at buffer position `index`."""
        assert self.phi_obs is not None and self.phi_next_obs is not None
        self.phi_obs[index] = phi_obs
        self.phi_next_obs[index] = phi_next_obs
        self.scored_by[index] = -1

    def _expert_pairs(self, count: int) -> tuple[Tensor, Tensor]:
        """`count` expert pairs: the set tiled to at least `count`, then drawn without
        replacement, so every pair appears about equally often."""
        n = self.expert_obs.shape[0]
        tiled = torch.arange(n, device=self.expert_obs.device).repeat(-(-count // n))
        pick = torch.randperm(len(tiled), generator=self.generator, device=tiled.device)[:count]
        index = tiled[pick]
        return self.expert_obs[index], self.expert_next_obs[index]

    def fit(self, agent_obs: Tensor, agent_next_obs: Tensor, steps: int) -> dict[str, float]:
        """`steps` full-batch Adam steps of the critic on these agent pairs."""
        expert_obs, expert_next = self._expert_pairs(agent_obs.shape[0])
        x_expert = self.critic.pair_input(
            embed(self.encoder, expert_obs), embed(self.encoder, expert_next)
        )
        x_agent = self.critic.pair_input(
            embed(self.encoder, agent_obs), embed(self.encoder, agent_next_obs)
        )
        stats: dict[str, Tensor] = {}
        for _ in range(steps):
            loss, stats = critic_loss(
                self.critic, x_expert, x_agent, self.config.gp_coef, self.generator
            )
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
        self.updates += 1
        # the last step's stats, read once (each read waits for a GPU's queued steps)
        info = {key: value.item() for key, value in stats.items()}
        return {**info, "critic/updates": float(self.updates)}

    def after_step(self, step: int, buffer: ReplayBuffer) -> dict[str, float]:
        c = self.config
        if self.online_encoder is not None and step >= self.learning_starts:
            self.online_stats.append(self._online_step(buffer))
        if step == self.learning_starts:
            return self._with_online_stats(
                self.fit(*buffer.recent(self.learning_starts), c.pretrain_steps)
            )
        if step > self.learning_starts and (step - self.learning_starts) % c.update_every == 0:
            return self._with_online_stats(self.fit(*buffer.recent(c.update_every), c.update_steps))
        return {}

    def _online_step(self, buffer: ReplayBuffer) -> dict[str, float]:
        """One auxiliary step of an online encoder (CURL) on a replay batch of states."""
        assert self.online_encoder is not None
        size = self.online_encoder.batch_size
        index = torch.randint(
            0, buffer.size, (size,), generator=self.generator, device=buffer.device
        )
        return self.online_encoder.auxiliary_update(buffer.obs[index], self.generator)

    def _with_online_stats(self, info: dict[str, float]) -> dict[str, float]:
        """Critic stats plus the online encoder's, averaged since the last critic update."""
        if self.online_stats:
            for key in self.online_stats[0]:
                info[key] = float(np.mean([s[key] for s in self.online_stats]))
            self.online_stats.clear()
        return info

    def pair_rewards(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        with torch.no_grad():
            return pseudo_reward(
                self.critic, embed(self.encoder, obs), embed(self.encoder, next_obs)
            )

    def batch_rewards(self, batch: Batch) -> Tensor:
        """With the cache, only transitions not yet scored by the current critic are scored:
        each at most once per critic update, whatever the buffer's size."""
        if self.phi_obs is None or self.phi_next_obs is None or batch.index is None:
            return self.pair_rewards(batch.obs, batch.next_obs)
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

    def checkpoint(self, buffer: ReplayBuffer) -> dict[str, Any]:
        """Critic, optimizer, schedule, generator, the online encoder's stats since the last
        critic update and its training state; with the cache, the stored transitions' rewards
        and the critic versions that scored them. Not the embeddings (2 x 256 floats per
        transition): `restore` recomputes them."""
        state: dict[str, Any] = {
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
            "generator": self.generator.get_state(),
            "online_stats": list(self.online_stats),
        }
        if self.caches_embeddings:
            state["cached_reward"] = self.cached_reward[: buffer.size].clone()
            state["scored_by"] = self.scored_by[: buffer.size].clone()
        if self.online_encoder is not None:
            state["encoder"] = self.online_encoder.training_state()
        return state

    def restore(self, state: dict[str, Any], buffer: ReplayBuffer) -> None:
        """`checkpoint`'s state; the embeddings of `buffer`'s transitions recomputed one
        transition at a time, as `observe` first computed them, so that they are the same
        numbers (a larger batch may round differently)."""
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = state["updates"]
        self.generator.set_state(state["generator"])
        self.online_stats = list(state["online_stats"])
        if self.caches_embeddings:
            for i in range(buffer.size):
                self.observe(i, buffer.obs[i : i + 1], buffer.next_obs[i : i + 1])
            self.cached_reward[: buffer.size] = state["cached_reward"]
            self.scored_by[: buffer.size] = state["scored_by"]
        if self.online_encoder is not None:
            self.online_encoder.load_training_state(state["encoder"])

    def save(self, out: Path) -> None:
        """The final critic as `out/critic.pt` (a state dict; the report's heat map reads it)."""
        state = self.critic.state_dict()
        write_with(out / "critic.pt", lambda tmp: torch.save(state, tmp))

    def evaluation_stats(self, obs: Tensor, next_obs: Tensor) -> dict[str, float]:
        with torch.no_grad():
            x = self.critic.pair_input(embed(self.encoder, obs), embed(self.encoder, next_obs))
            f = self.critic(x)
        return {
            "pseudo_reward": torch.sigmoid(-f).mean().item(),
            "pseudo_reward_raw": (-f).mean().item(),
        }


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
        # with a shared encoder every source is a caching WassersteinReward (`shared_encoder`)
        self.caching = [s for s in self.sources if isinstance(s, WassersteinReward)]
        self.score_together = (
            self.shared_encoder is not None
            and len(self.caching) > 1
            and all(s.score_whole_batch for s in self.caching)
            and StackedCritics.can_stack([s.critic for s in self.caching])
        )
        self.cached_phi_obs = [s.phi_obs for s in self.caching if s.phi_obs is not None]
        self.cached_phi_next_obs = [
            s.phi_next_obs for s in self.caching if s.phi_next_obs is not None
        ]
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
    if not all(isinstance(s, WassersteinReward) and s.caches_embeddings for s in sources):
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
