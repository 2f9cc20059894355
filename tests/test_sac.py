"""SAC (baselines/sac.py), PWIL's learner."""

from __future__ import annotations

import torch

from baselines.sac import SAC
from lwail.rl.td3 import Batch


def test_sac_critics_learn_a_one_step_return_and_the_temperature_follows_entropy():
    torch.manual_seed(0)
    generator = torch.Generator().manual_seed(0)
    agent = SAC(
        obs_dim=4,
        act_dim=2,
        max_action=1.0,
        hidden=(32, 32),
        actor_lr=3e-4,
        critic_lr=1e-3,
        temperature_lr=1e-2,
        initial_temperature=1.0,
        target_entropy=-10.0,  # far below the policy's: the temperature must fall
        gamma=0.99,
        tau=0.005,
        log_std_bounds=(-5.0, 2.0),
        device="cpu",
        generator=generator,
    )
    obs = torch.randn(64, 4, generator=generator)
    actions = torch.rand(64, 2, generator=generator) * 2 - 1
    batch = Batch(obs, actions, obs[:, 0], obs, torch.ones(64))  # terminal: Q's target is r
    first = agent.update(batch)
    for _ in range(300):
        last = agent.update(batch)
    assert last["sac/critic_loss"] < 0.1 * first["sac/critic_loss"]
    assert last["sac/temperature"] < 0.5 * first["sac/temperature"]
    assert agent.act(obs[0]).shape == (1, 2) and agent.deterministic(obs).abs().max() < 1.0
