"""The per-step path of the off-policy loop reads nothing back to the host.

On a GPU every such read (`.item()`, `.tolist()`, `float(t)`, `if t:`, and indexing by a
boolean mask, whose result size is a value on the device) waits for all queued kernels, which
is what keeps a small TD3 update from running at the device's speed. The loop's only read per
step is the action the env needs. Checked here on CPU by making those reads raise while the
per-step pieces run: storing a transition, sampling, scoring the batch as a GPU does, the TD3
update (plain, compiled, stacked) and the train-stats accumulation.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest
import torch

from lwail.fast.scoring import CachedRewards, SeedRewards
from lwail.fast.seed_buffers import SeedBuffers
from lwail.fast.stacked import StackedTD3
from lwail.rl.critic import CriticConfig
from lwail.rl.icvf import ICVF, GoalSampler, ICVFConfig, Phi
from lwail.rl.rewards import WassersteinReward
from lwail.rl.td3 import TD3, CompileMode, TD3Config
from lwail.runs import Run, TrainStats
from lwail.training.loop import Agents, SingleAgent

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


def transitions(rng: np.random.Generator, count: int) -> tuple[np.ndarray, ...]:
    """`count` seeds' transitions, one each: (K, obs), (K, act), (K,), (K, obs), K flags."""
    obs = rng.normal(size=(count, 4)).astype(np.float32)
    actions = rng.uniform(-1, 1, (count, 2))
    return obs, actions, np.full(count, 0.5), obs + 0.1, np.zeros(count, dtype=bool)


def wasserstein(encoder: Phi, rng: np.random.Generator) -> CachedRewards:
    expert = rng.normal(size=(20, 4)).astype(np.float32)
    reward = WassersteinReward(
        encoder=copy.deepcopy(encoder),
        config=CriticConfig(),
        expert_obs=expert,
        expert_next_obs=expert + 0.1,
        learning_starts=10,
        device="cpu",
        generator=torch.Generator().manual_seed(0),
    )
    return CachedRewards(reward, 100, score_whole_batch=True)  # what a GPU does


@pytest.mark.parametrize("compile_mode", [None, "default"])
def test_store_sample_score_update_and_log_make_no_host_read(monkeypatch, tmp_path, compile_mode):
    """The loop's step for one seed (its TD3 plain or compiled) and for two stacked."""
    rng = np.random.default_rng(0)
    encoder = Phi(4).requires_grad_(False)
    single = SingleAgent(make_td3(0, compile_mode))
    members = [make_td3(1), make_td3(2)]
    stacked = StackedTD3(members, [m.generator for m in members])  # type: ignore[misc]
    loops = []
    for agents, count in ((single, 1), (stacked, 2)):
        buffers = SeedBuffers(count, 4, 2, 100, "cpu")
        sources = SeedRewards([wasserstein(encoder, rng) for _ in range(count)])
        assert sources.shared_encoder is not None  # the seeds' phi is embedded once per step
        assert sources.score_together == (count > 1)  # and their batches scored in one pass
        for _ in range(64):
            index = buffers.position
            sources.observe(index, *buffers.add(*transitions(rng, count)))
        stats = [
            TrainStats(Run(tmp_path / f"{count}-{k}", "lwail", {}), "TD3") for k in range(count)
        ]
        loops.append((agents, buffers, sources, stats))

    def step(agents: Agents, buffers: SeedBuffers, sources: SeedRewards, stats: list) -> None:
        index = buffers.position
        sources.observe(index, *buffers.add(*transitions(rng, len(stats))))
        batch = buffers.sample(32, agents.generators)
        batch = dataclasses.replace(batch, rewards=sources.batch_rewards(batch))
        mean_rewards = batch.rewards.mean(-1)
        for k, info in enumerate(agents.update(batch)):
            stats[k].add({**info, "train/reward": mean_rewards[k]})

    # compiling may read; the compiled steps not (warmed up on batches laid out as the loop's)
    for _ in range(single.agent.config.policy_delay):
        step(*loops[0])
    with no_host_reads(monkeypatch):
        for _ in range(4):
            for loop in loops:
                step(*loop)
    warmup = single.agent.config.policy_delay
    for (_, _, _, stats), updates in zip(loops, (warmup + 4, 4), strict=True):
        for log in stats:
            assert len(log.means["td3/critic_loss"]) == updates
            assert len(log.means["td3/actor_loss"]) == updates // 2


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
