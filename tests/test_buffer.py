"""The replay buffer: what is stored is what is sampled, field by field, around the ring."""

from __future__ import annotations

import numpy as np
import torch

from lwail.fast.seed_buffers import SeedBuffers
from lwail.rl.buffer import ReplayBuffer


def transition(i: int) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]:
    """Transition i, every field telling i apart: (obs, action, reward, next obs, terminated)."""
    obs = np.array([i, i + 0.5, -i], dtype=np.float32)
    return obs, np.array([0.01 * i, -0.01 * i]), float(10 * i), obs + 1000.0, i % 3 == 0


def test_sampled_fields_are_the_stored_transitions_and_the_ring_keeps_the_newest():
    buffer = ReplayBuffer(3, 2, capacity=8, device="cpu")
    for i in range(11):  # three past the capacity: 0, 1 and 2 overwritten by 8, 9 and 10
        assert buffer.position == i % 8
        obs_t, next_obs_t = buffer.add(*transition(i))
        torch.testing.assert_close(obs_t, torch.as_tensor(transition(i)[0]))
        torch.testing.assert_close(next_obs_t, torch.as_tensor(transition(i)[3]))
    assert (buffer.size, buffer.position, buffer.added) == (8, 3, 11)

    batch = buffer.sample(64, torch.Generator().manual_seed(0))
    assert batch.index is not None and set(batch.index.tolist()) == set(range(8))
    for row, slot in enumerate(batch.index.tolist()):
        i = slot + 8 if slot < 3 else slot  # the transition now in that slot
        obs, action, reward, next_obs, terminated = transition(i)
        torch.testing.assert_close(batch.obs[row], torch.as_tensor(obs))
        torch.testing.assert_close(batch.actions[row], torch.as_tensor(action, dtype=torch.float32))
        torch.testing.assert_close(batch.next_obs[row], torch.as_tensor(next_obs))
        assert batch.rewards[row].item() == reward
        assert batch.terminated[row].item() == float(terminated)

    recent_obs, recent_next = buffer.recent(4)  # oldest first, across the wrap
    assert recent_obs[:, 0].tolist() == [7.0, 8.0, 9.0, 10.0]
    torch.testing.assert_close(recent_next, recent_obs + 1000.0)


def test_seed_buffers_store_each_seeds_rows_and_sample_as_each_buffer_would():
    buffers = SeedBuffers(3, 3, 2, capacity=8, device="cpu")
    for i in range(10):  # seed k's transition i is transition(100 * k + i), around the ring
        rows = [transition(100 * k + i) for k in range(3)]
        fields = [np.stack([row[f] for row in rows]) for f in range(5)]
        obs_t, next_obs_t = buffers.add(*fields)
        torch.testing.assert_close(obs_t, torch.as_tensor(fields[0]))
        torch.testing.assert_close(next_obs_t, torch.as_tensor(fields[3]))
    alone = ReplayBuffer(3, 2, capacity=8, device="cpu")  # seed 2's, filled on its own
    for i in range(10):
        alone.add(*transition(200 + i))
    assert torch.equal(buffers.buffers[2].storage, alone.storage)
    assert [(b.size, b.position) for b in buffers.buffers] == [(8, 2)] * 3

    batch = buffers.sample(16, [torch.Generator().manual_seed(k) for k in range(3)])
    assert batch.obs.shape == (3, 16, 3) and batch.rewards.shape == (3, 16)
    for k, buffer in enumerate(buffers.buffers):
        own = buffer.sample(16, torch.Generator().manual_seed(k))
        member = batch.member(k)
        for field in ("obs", "actions", "rewards", "next_obs", "terminated", "index"):
            assert torch.equal(getattr(member, field), getattr(own, field)), field
    # the seeds' rows stayed apart: seed k's rewards are 10 (100 k + i)
    assert (batch.rewards[1] >= 1000).all() and (batch.rewards[1] < 2000).all()
