"""The per-step path of the off-policy loop reads nothing back to the host.

On a GPU every such read (`.item()`, `.tolist()`, `float(t)`, `if t:`, and indexing by a
boolean mask, whose result size is a value on the device) waits for all queued kernels, which
is what keeps a small TD3 update from running at the device's speed. The loop's only read per
step is the action the env needs. Checked here on CPU by making those reads raise while the
per-step pieces run: storing a transition, sampling, scoring the batch as a GPU does, the TD3
update (plain, compiled, stacked) and the train-stats accumulation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest
import torch

from lwail.buffer import ReplayBuffer
from lwail.config import CriticConfig
from lwail.icvf import ICVF, GoalSampler, ICVFConfig, Phi
from lwail.rewards import WassersteinReward
from lwail.runs import Run, TrainStats
from lwail.stacked import StackedTD3
from lwail.td3 import TD3, Batch, CompileMode, TD3Config

HOST_READS = ("item", "tolist", "numpy", "__bool__", "__float__", "__int__", "__index__")


class HostRead(AssertionError):
    pass


@contextmanager
def no_host_reads(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    def refuse(name: str) -> Callable[..., None]:
        def read(self: torch.Tensor, *args: object, **kwargs: object) -> None:
            raise HostRead(f"Tensor.{name} in the per-step path")

        return read

    get, put = torch.Tensor.__getitem__, torch.Tensor.__setitem__

    def masked(index: object) -> bool:  # a boolean mask's result size is a value on the device
        items = index if isinstance(index, tuple) else (index,)
        return any(isinstance(i, torch.Tensor) and i.dtype == torch.bool for i in items)

    def getitem(self: torch.Tensor, index: object) -> torch.Tensor:
        if masked(index):
            raise HostRead("boolean-mask indexing in the per-step path")
        return get(self, index)

    def setitem(self: torch.Tensor, index: object, value: object) -> None:
        if masked(index):
            raise HostRead("boolean-mask assignment in the per-step path")
        put(self, index, value)

    with monkeypatch.context() as patch:
        for name in HOST_READS:
            patch.setattr(torch.Tensor, name, refuse(name))
        patch.setattr(torch.Tensor, "__getitem__", getitem)
        patch.setattr(torch.Tensor, "__setitem__", setitem)
        yield


def test_the_guard_catches_host_reads(monkeypatch):
    x = torch.ones(3)
    with no_host_reads(monkeypatch):
        with pytest.raises(HostRead):
            x.sum().item()
        with pytest.raises(HostRead):
            x[x > 0]
        assert torch.equal(x[torch.tensor([0, 2])], torch.ones(2))  # integer indices are fine
    assert x.sum().item() == 3.0 and len(x[x > 0]) == 3  # and it is lifted afterwards


def make_td3(seed: int, compile_mode: CompileMode | None = None) -> TD3:
    torch.manual_seed(seed)
    return TD3(
        obs_dim=4,
        act_dim=2,
        max_action=1.0,
        config=TD3Config(hidden=(16, 16), batch_size=32),
        generator=torch.Generator().manual_seed(seed),
        compile_mode=compile_mode,
    )


def filled_buffer(rng: np.random.Generator) -> ReplayBuffer:
    buffer = ReplayBuffer(4, 2, 100, "cpu")
    for _ in range(64):
        obs = rng.normal(size=4).astype(np.float32)
        buffer.add(obs, rng.uniform(-1, 1, 2), 1.0, obs + 0.1, False)
    return buffer


@pytest.mark.parametrize("compile_mode", [None, "default"])
def test_store_sample_score_update_and_log_make_no_host_read(monkeypatch, tmp_path, compile_mode):
    rng = np.random.default_rng(0)
    buffer = filled_buffer(rng)
    expert = rng.normal(size=(20, 4)).astype(np.float32)
    reward = WassersteinReward(
        encoder=Phi(4).requires_grad_(False),
        config=CriticConfig(),
        expert_obs=expert,
        expert_next_obs=expert + 0.1,
        learning_starts=10,
        device="cpu",
        generator=torch.Generator().manual_seed(0),
        cache_capacity=100,
        score_whole_batch=True,  # what a GPU does
    )
    for i in range(buffer.size):
        reward.observe(i, buffer.obs[i : i + 1], buffer.next_obs[i : i + 1])
    agent = make_td3(0, compile_mode)
    seeds = [make_td3(1), make_td3(2)]
    stacked = StackedTD3(seeds, [s.generator for s in seeds])  # type: ignore[misc]
    generator = torch.Generator().manual_seed(3)
    stats = TrainStats(Run(tmp_path / "run", "lwail", {}), "TD3 update")

    def scored_batch() -> Batch:
        batch = buffer.sample(32, generator)
        return dataclasses.replace(batch, rewards=reward.batch_rewards(batch))

    # compiling may read; the compiled steps not. Warmed up on batches laid out as the loop's
    # (a scored batch's rewards are their own tensor, not a view of the sampled rows).
    for _ in range(agent.config.policy_delay):
        agent.update(scored_batch())
    with no_host_reads(monkeypatch):
        for _ in range(4):
            obs = rng.normal(size=4).astype(np.float32)
            index = buffer.position
            obs_t, next_obs_t = buffer.add(obs, rng.uniform(-1, 1, 2), 0.5, obs + 0.1, False)
            reward.observe(index, obs_t[None], next_obs_t[None])
            batch = scored_batch()
            info = agent.update(batch)
            stats.add({**info, "train/reward": batch.rewards.mean()})
            stacked.update([buffer.sample(32, generator), buffer.sample(32, generator)])
    assert len(stats.means["td3/critic_loss"]) == 4 and len(stats.means["td3/actor_loss"]) == 2


def test_icvf_steps_make_no_host_read(monkeypatch):
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(200, 4)).astype(np.float32)
    ends = np.zeros(200, dtype=bool)
    ends[99::100] = True
    config = ICVFConfig(batch_size=16)
    sampler = GoalSampler(obs, obs + 0.1, ends, config, rng)
    model = ICVF(4, config)
    with no_host_reads(monkeypatch):
        for _ in range(3):
            info = model.update(sampler.sample(config.batch_size))
    assert set(info) == {"icvf/loss", "icvf/value", "icvf/advantage"}
