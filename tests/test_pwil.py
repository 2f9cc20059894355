"""PWIL (baselines/pwil.py), written from its paper and release: the coupling on states and on
state-action pairs, the reward wrapper, the expert-mixed replay, and what its smoke runs (SAC
on (s, a) atoms, the paper's; TD3 on states) record."""

from __future__ import annotations

import json
import math
from itertools import pairwise

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch

from baselines.pwil import (
    MixedReplay,
    PWILConfig,
    PWILRewarder,
    PWILRewardWrapper,
    PWILTD3Config,
    make_rewarder,
)
from lwail.data.demonstrations import Demonstrations
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.rewards import TRUE_REWARD
from lwail.tasks import get_task


def expert_atoms(n: int = 50, d: int = 11, seed: int = 0) -> np.ndarray:
    scale = np.linspace(0.1, 3.0, d)  # dimensions of different spread: the std matters
    return np.random.default_rng(seed).normal(0.0, 1.0, (n, d)) * scale


def episode_rewards(rewarder: PWILRewarder, atoms: np.ndarray) -> list[float]:
    rewarder.reset()
    return [rewarder.reward(atom) for atom in atoms]


def test_pwil_replaying_the_expert_earns_alpha_at_every_step():
    atoms = expert_atoms()
    rewarder = PWILRewarder(atoms, horizon=len(atoms), alpha=5.0, beta=5.0)
    rewards = episode_rewards(rewarder, atoms)
    np.testing.assert_allclose(rewards, 5.0, rtol=0, atol=1e-12)
    assert rewarder.transported == pytest.approx(1.0, abs=1e-9)
    # a longer horizon (the env's 1000 steps) than the demonstration: still on expert mass
    long = PWILRewarder(atoms, horizon=1000)
    np.testing.assert_allclose(episode_rewards(long, atoms), 5.0, atol=1e-12)


def test_pwil_reward_falls_as_the_agent_moves_away():
    atoms = expert_atoms()
    rewarder = PWILRewarder(atoms, horizon=len(atoms))
    std = atoms.std(axis=0)
    totals = [sum(episode_rewards(rewarder, atoms + k * std)) for k in (0.0, 0.05, 0.2, 1.0)]
    assert all(a > b for a, b in pairwise(totals)), totals
    shifted = episode_rewards(rewarder, atoms + 0.2 * std)
    assert max(shifted) < 5.0
    # reward(cost) = alpha * exp(-beta * T / sqrt(d) * cost), the cost in standardized units
    rewarder.reset()
    cost = rewarder.cost(atoms[0] + 0.2 * std)
    assert cost == pytest.approx(0.2 * math.sqrt(11) / len(atoms))


@pytest.mark.parametrize("n, horizon", [(50, 50), (37, 50), (200, 30)])
def test_pwil_moves_unit_mass_per_episode(n, horizon):
    atoms = expert_atoms(n)
    rewarder = PWILRewarder(atoms, horizon=horizon)
    agent = np.random.default_rng(1).normal(0.0, 2.0, (horizon, atoms.shape[1]))
    rewards = episode_rewards(rewarder, agent)
    assert rewarder.transported == pytest.approx(1.0, abs=1e-9)
    assert rewarder.weights.sum() == pytest.approx(0.0, abs=1e-9)
    assert all(0.0 < r <= 5.0 for r in rewards)
    rewarder.reset()
    assert rewarder.transported == 0.0 and rewarder.weights.sum() == pytest.approx(1.0)


def test_pwil_wrapper_replaces_the_reward_keeps_the_true_one_and_resets():
    atoms = expert_atoms(40)
    env = PWILRewardWrapper(gym.make("Hopper-v5"), PWILRewarder(atoms, 1000), use_actions=False)
    reference = PWILRewarder(atoms, 1000)
    plain = gym.make("Hopper-v5")
    rng = np.random.default_rng(0)
    for episode in range(2):
        obs, _ = env.reset(seed=episode)
        plain_obs, _ = plain.reset(seed=episode)
        reference.reset()
        assert env.rewarder.transported == 0.0
        for _ in range(5):
            action = rng.uniform(-1, 1, 3).astype(np.float32)
            expected = reference.reward(obs)
            obs, reward, *_, info = env.step(action)
            plain_obs, true_reward, *_ = plain.step(action)
            assert reward == pytest.approx(expected)
            assert info[TRUE_REWARD] == pytest.approx(true_reward)
            np.testing.assert_allclose(obs, plain_obs)


def test_pwil_state_action_atoms_couple_the_actions_too():
    task = get_task("hopper")
    rng = np.random.default_rng(0)
    demos = Demonstrations(
        observations=rng.normal(0, 1, (60, 11)).astype(np.float32),
        next_observations=rng.normal(0, 1, (60, 11)).astype(np.float32),
        actions=rng.uniform(-1, 1, (60, 3)).astype(np.float32),
    )
    pairs = make_rewarder(demos, task, PWILConfig())  # the paper's default: (s, a) atoms
    states = make_rewarder(demos, task, PWILTD3Config())
    assert pairs.atoms.shape == (60, 14) and states.atoms.shape == (60, 11)
    expert = np.concatenate([demos.observations, demos.actions], axis=1)
    np.testing.assert_allclose(episode_rewards(pairs, expert), 5.0, atol=1e-12)
    # the expert's states with other actions: state atoms cannot tell, state-action atoms can
    other = np.concatenate([demos.observations, -demos.actions], axis=1)
    assert max(episode_rewards(pairs, other)) < 5.0
    np.testing.assert_allclose(episode_rewards(states, demos.observations), 5.0, atol=1e-12)

    env = PWILRewardWrapper(gym.make("Hopper-v5"), pairs, use_actions=True)
    reference = make_rewarder(demos, task, PWILConfig())
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        expected = reference.reward(np.concatenate([obs, action]))  # s_t with the a_t taken in it
        obs, reward, *_ = env.step(action)
        assert reward == pytest.approx(expected)


@pytest.mark.parametrize("fraction, expert_rows", [(0.5, 32), (0.25, 16), (0.0, 0)])
def test_pwil_batches_mix_expert_transitions_in_the_configured_fraction(fraction, expert_rows):
    buffer = ReplayBuffer(11, 3, 500, "cpu")
    rng = np.random.default_rng(0)
    for i in range(500):  # agent transitions: obs[0] = -1 - i, reward 0.5, some terminal
        obs = np.r_[-1.0 - i, np.zeros(10)]
        buffer.add(obs, rng.uniform(-1, 1, 3), 0.5, obs + 1.0, i % 7 == 0)
    demos = Demonstrations(  # expert transitions: obs[0] = j >= 0
        observations=np.c_[np.arange(100.0), np.ones((100, 10))].astype(np.float32),
        next_observations=np.c_[np.arange(100.0) + 0.5, np.ones((100, 10))].astype(np.float32),
        actions=rng.uniform(-1, 1, (100, 3)).astype(np.float32),
    )
    replay = MixedReplay(buffer, demos, expert_reward=5.0, expert_fraction=fraction)
    batch = replay.sample(64, torch.Generator().manual_seed(0))
    assert batch.obs.shape == (64, 11) and batch.rewards.shape == batch.terminated.shape == (64,)
    from_expert = batch.obs[:, 0] >= 0
    assert from_expert.sum() == expert_rows == replay.expert_rows(64)
    assert not from_expert[: 64 - expert_rows].any()  # the agent's rows first
    expert = batch.obs[from_expert, 0].long()
    assert len(set(expert.tolist())) == expert_rows  # drawn without replacement
    torch.testing.assert_close(batch.actions[from_expert], torch.from_numpy(demos.actions)[expert])
    torch.testing.assert_close(batch.next_obs[from_expert, 0], expert.float() + 0.5)
    assert (batch.rewards[from_expert] == 5.0).all() and (batch.terminated[from_expert] == 0).all()
    assert (batch.rewards[~from_expert] == 0.5).all()


def test_pwil_smoke_run_learns_with_sac_from_state_action_atoms_and_expert_rows(smoke_run):
    out = smoke_run("pwil")  # the paper's setting: SAC, (s, a) atoms, expert rows in its batches
    train = pd.read_csv(out / "train.csv")
    assert train["train/reward"].between(0, 5).all() and "sac/critic_loss" in train
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["atoms"] == "state-action" and saved["expert_fraction"] == 0.5
    assert saved["target_entropy"] == -3.0  # -|A|, resolved for hopper


def test_pwil_td3_states_smoke_run_learns_with_td3_from_state_atoms(smoke_run):
    out = smoke_run("pwil-td3-states")
    train = pd.read_csv(out / "train.csv")
    assert train["train/reward"].between(0, 5).all() and "td3/critic_loss" in train
    assert json.loads((out / "config.json").read_text())["config"]["atoms"] == "state"
