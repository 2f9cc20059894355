"""LWAIL's replay batches scored from cached embeddings (lwail/fast/scoring.py), one seed and K
seeds at once, held to the plain reward's scores."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from torch import Tensor

from lwail.fast.scoring import CachedRewards, SeedRewards
from lwail.fast.seed_buffers import SeedBuffers
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.critic import Critic, CriticConfig
from lwail.rl.embedding import Identity
from lwail.rl.icvf import Phi
from lwail.rl.rewards import WassersteinReward


def small_source(encoder: torch.nn.Module, rng: np.random.Generator) -> WassersteinReward:
    """LWAIL's reward on 3-d states with this encoder, 50 made-up expert pairs."""
    expert = rng.normal(1.0, 1.0, (50, 3)).astype(np.float32)
    return WassersteinReward(
        encoder=encoder,
        config=CriticConfig(),
        expert_obs=expert,
        expert_next_obs=expert + 0.1,
        learning_starts=50,
        device="cpu",
        generator=torch.Generator(),
    )


def cached_source(
    encoder: torch.nn.Module,
    rng: np.random.Generator,
    capacity: int,
    score_whole_batch: bool | None = None,
) -> CachedRewards:
    return CachedRewards(small_source(encoder, rng), capacity, score_whole_batch)


@pytest.mark.parametrize("score_whole_batch", [False, True])
def test_cached_embeddings_score_batches_like_encoding_them(score_whole_batch: bool):
    torch.manual_seed(0)
    phi = Phi(3).requires_grad_(False)
    rng = np.random.default_rng(0)
    cached = cached_source(phi, rng, 100, score_whole_batch)
    plain = small_source(phi, rng)
    plain.critic.load_state_dict(cached.critic.state_dict())
    buffer = ReplayBuffer(3, 1, 100, "cpu")
    for _ in range(100):
        obs = rng.normal(0, 1, 3).astype(np.float32)
        as_row = torch.as_tensor(obs)[None]
        cached.observe(buffer.position, as_row, as_row + 0.1)
        buffer.add(obs, np.zeros(1), 0.0, obs + 0.1, False)
    batch = buffer.sample(64, torch.Generator().manual_seed(1))
    before = cached.batch_rewards(batch)
    torch.testing.assert_close(before, plain.batch_rewards(batch))
    # a critic update makes every cached reward stale: they are scored again, by the new critic
    cached.reward.fit(*buffer.recent(50), steps=5)
    plain.critic.load_state_dict(cached.critic.state_dict())
    after = cached.batch_rewards(batch)
    assert torch.all(after != before)
    torch.testing.assert_close(after, plain.batch_rewards(batch))


def test_seeds_sharing_a_phi_embed_their_transitions_in_one_pass_with_the_same_result():
    torch.manual_seed(0)
    phi = Phi(3).requires_grad_(False)
    rng = np.random.default_rng(0)

    def source(encoder: torch.nn.Module) -> CachedRewards:
        return cached_source(encoder, rng, 20)

    shared = SeedRewards([source(copy.deepcopy(phi)) for _ in range(3)])
    alone = [source(copy.deepcopy(phi)) for _ in range(3)]
    assert shared.shared_encoder is not None
    for index in range(20):
        obs = torch.as_tensor(rng.normal(size=(3, 3)), dtype=torch.float32)
        shared.observe(index, obs, obs + 0.1)
        for k, own in enumerate(alone):
            own.observe(index, obs[k : k + 1], obs[k : k + 1] + 0.1)
    for together, own in zip(shared.sources, alone, strict=True):
        assert isinstance(together, CachedRewards)
        torch.testing.assert_close(together.phi_obs, own.phi_obs)
        torch.testing.assert_close(together.phi_next_obs, own.phi_next_obs)
    assert not torch.allclose(alone[0].phi_obs, alone[1].phi_obs)  # each seed its own rows
    # Encoders that differ (a seed-trained phi, an online one) embed seed by seed.
    other = Phi(3).requires_grad_(False)
    assert SeedRewards([source(phi), source(other)]).shared_encoder is None
    assert SeedRewards([source(phi), source(Identity(3))]).shared_encoder is None


def test_seeds_scoring_whole_batches_score_them_in_one_pass_like_each_alone():
    torch.manual_seed(0)
    phi = Phi(3).requires_grad_(False)
    rng = np.random.default_rng(0)
    # 3 seeds, each with its own critic (drawn from torch's generator) and embeddings
    sources = [cached_source(copy.deepcopy(phi), rng, 40, score_whole_batch=True) for _ in range(3)]
    seeds = SeedRewards(sources)
    assert seeds.score_together
    buffers = SeedBuffers(3, 3, 1, 40, "cpu")
    for _ in range(40):
        obs = rng.normal(size=(3, 3)).astype(np.float32)
        index = buffers.position
        obs_t, next_t = buffers.add(obs, np.zeros((3, 1)), np.zeros(3), obs + 0.1, [False] * 3)
        seeds.observe(index, obs_t, next_t)
    generators = [torch.Generator().manual_seed(k) for k in range(3)]

    def check() -> Tensor:
        batch = buffers.sample(32, generators)
        together = seeds.batch_rewards(batch)
        alone = torch.stack([s.batch_rewards(batch.member(k)) for k, s in enumerate(sources)])
        torch.testing.assert_close(together, alone)
        return together

    first = check()
    assert not torch.allclose(first[0], first[1])  # each seed scored by its own critic
    # One seed's critic updates: the stacked critics follow it, the other seeds' rewards stay.
    sources[1].reward.fit(*buffers.buffers[1].recent(20), steps=5)
    check()
    # Seeds scoring only stale pairs (CPU), or critics of other shapes, score seed by seed.
    assert not SeedRewards([cached_source(phi, rng, 4) for _ in range(2)]).score_together
    wide = cached_source(phi, rng, 4, score_whole_batch=True)
    wide.reward.critic = Critic(phi.dim, (8,))
    assert not SeedRewards([sources[0], wide]).score_together
