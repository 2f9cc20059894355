"""PWIL, WDAIL and IQ-Learn, written here from their papers and releases: PWIL's coupling (on
states and on state-action pairs) and its expert-mixed replay, the WDAIL critic, IQ-Learn's loss
by hand, the trainer's env-wrapper hook, and smoke runs of every method (and its variants) on
real Hopper."""

from __future__ import annotations

import json
import math
from itertools import pairwise

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize
from torch import nn

from baselines.common import draw_indices, make_ppo, make_venv
from baselines.iqlearn import SquashedGaussianActor, iq_loss, resolve
from baselines.pwil import (
    MixedReplay,
    PWILConfig,
    PWILRewarder,
    PWILRewardWrapper,
    PWILTD3Config,
    make_rewarder,
)
from baselines.sac import SAC
from baselines.wdail import (
    CriticOnRollout,
    DeferredRewardVecEnv,
    WDAILCritic,
    state_features,
    wdail_critic_loss,
    wdail_reward,
)
from lwail.buffer import ReplayBuffer
from lwail.config import OffPolicyConfig
from lwail.data.demos import Demonstrations, expert_demonstrations
from lwail.methods import get_method, run_method
from lwail.rewards import EnvReward
from lwail.runs import Run
from lwail.tasks import get_task
from lwail.td3 import Batch
from lwail.trainer import TRUE_REWARD, train_off_policy

CURVE_COLUMNS = {
    "step",
    "return",
    "return_std",
    "normalized_score",
    "normalized_score_std",
    "episode_length",
    "true_reward_per_step",
}


# --- PWIL --------------------------------------------------------------------------------------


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


def test_pwil_sac_critics_learn_a_one_step_return_and_the_temperature_follows_entropy():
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


def test_trainer_wraps_only_the_training_env_and_logs_true_returns(tmp_path):
    class ZeroReward(gym.Wrapper):
        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            return obs, 0.0, terminated, truncated, {**info, TRUE_REWARD: reward}

    config = OffPolicyConfig(
        total_steps=1000, eval_every=1000, eval_episodes=1, start_steps=1000, learning_starts=990
    )
    run = Run(tmp_path / "run", "td3", {})
    train_off_policy(config, EnvReward(), run, progress=False, env_wrapper=ZeroReward)
    row = run.train[-1]
    assert row["train/reward"] == 0.0  # TD3 learned from the wrapper's reward
    assert row["train/episode_return"] > 0.0  # the log counts Hopper's own reward
    assert run.curve[-1]["return"] > 0.0  # evaluation on the unwrapped env


# --- WDAIL -------------------------------------------------------------------------------------


def test_wdail_critic_separates_two_shifted_gaussians():
    torch.manual_seed(0)
    critic = WDAILCritic(4, (100, 100))
    optimizer = torch.optim.Adam(critic.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(0)
    expert, agent = torch.randn(256, 4) + 1.0, torch.randn(256, 4) - 1.0
    for _ in range(200):
        loss, info = wdail_critic_loss(critic, expert, agent, 10.0, generator)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert info["critic/d_expert"] > info["critic/d_agent"] + 1.0
    assert info["critic/wasserstein"] > 0.5  # tanh D well apart, the penalty kept it tame
    with torch.no_grad():
        d_expert, d_agent = critic(expert), critic(agent)
    for form in ("exp", "sigmoid", "identity", "softplus"):
        assert wdail_reward(d_expert, form).mean() > wdail_reward(d_agent, form).mean()


def test_wdail_gradient_penalty_vanishes_for_a_unit_lipschitz_linear_critic():
    critic = nn.Linear(2, 1)
    with torch.no_grad():
        critic.weight.copy_(torch.tensor([[0.6, 0.8]]))
    expert, agent = torch.randn(64, 2) + 1.0, torch.randn(64, 2)
    loss, info = wdail_critic_loss(critic, expert, agent, 10.0)
    assert abs(info["critic/gradient_penalty"]) < 1e-10
    with torch.no_grad():
        expected = -(torch.tanh(critic(expert)).mean() - torch.tanh(critic(agent)).mean())
    assert loss.item() == pytest.approx(expected.item(), abs=1e-6)


def test_wdail_reward_forms():
    d = torch.tensor([-2.0, 0.0, 3.0])
    torch.testing.assert_close(wdail_reward(d, "exp"), d.exp())
    torch.testing.assert_close(wdail_reward(d, "identity"), d)
    torch.testing.assert_close(wdail_reward(d, "softplus"), -torch.log(1 - torch.sigmoid(d)))


def test_wdail_rollout_holds_the_updated_critics_rewards(tmp_path, hopper_expert):
    config = get_method("wdail").config("smoke")
    task = get_task("hopper")
    demos = expert_demonstrations(task)
    buffer = ReplayBuffer(11, 3, config.ppo.rollout_steps, "cpu")
    inner = DeferredRewardVecEnv(make_venv(task, config.ppo.n_envs, 0), buffer, "cpu")
    normalizer = VecNormalize(inner, norm_obs=True, norm_reward=False, clip_obs=10.0)
    critic = CriticOnRollout(
        config=config.critic,
        reward_form="exp",
        demos=demos,
        buffer=buffer,
        features=state_features(None, normalizer, "cpu"),
        feature_dim=11,
        normalizer=normalizer,
        freeze_obs_norm_after=1,
        run=Run(tmp_path, "wdail", {}),
        device="cpu",
        seed=0,
    )
    seen = {}

    class Spy(BaseCallback):
        def _on_step(self):
            return True

        def _on_rollout_end(self):
            rollout = self.model.rollout_buffer
            seen["rewards"], seen["advantages"] = rollout.rewards.copy(), rollout.advantages.copy()
            seen["gae"] = gae(
                rollout.rewards,
                rollout.values,
                rollout.episode_starts,
                self.locals["values"].numpy().ravel(),
                self.locals["dones"],
                config.ppo.gamma,
                config.ppo.gae_lambda,
            )
            with torch.no_grad():
                x = critic.critic_input(
                    *(t.numpy() for t in (buffer.obs, buffer.actions, buffer.next_obs))
                )
                seen["expected"] = critic.critic(x).exp().numpy().reshape(rollout.rewards.shape)

    learner = make_ppo(config.ppo, normalizer, 0, "cpu", linear_lr_decay=True)
    learner.learn(total_timesteps=config.ppo.rollout_steps, callback=[critic, Spy()])
    # 0 from the env + the updated critic's exp(D) (no episode reaches the time limit here, so
    # SB3 added no bootstrap term), and the advantages are GAE's of these rewards
    np.testing.assert_allclose(seen["rewards"], seen["expected"], rtol=1e-5)
    np.testing.assert_allclose(seen["advantages"], seen["gae"], rtol=1e-4, atol=1e-5)
    assert critic.rollouts == 1 and not normalizer.training  # statistics frozen after 1 rollout


def gae(rewards, values, starts, last_values, last_dones, gamma, lam):
    """GAE(lambda) advantages of an (n_steps, n_envs) rollout, written out."""
    advantages, running = np.zeros_like(rewards), 0.0
    for t in reversed(range(len(rewards))):
        last = t == len(rewards) - 1
        alive = 1.0 - (last_dones if last else starts[t + 1])
        next_values = last_values if last else values[t + 1]
        delta = rewards[t] + gamma * next_values * alive - values[t]
        running = delta + gamma * lam * alive * running
        advantages[t] = running
    return advantages


def test_draw_indices_tiles_a_small_set_evenly():
    generator = torch.Generator().manual_seed(0)
    index = draw_indices(10, 25, generator)
    counts = torch.bincount(index, minlength=10)
    assert len(index) == 25 and counts.min() >= 2 and counts.max() <= 3
    assert len(set(draw_indices(100, 30, generator).tolist())) == 30


# --- IQ-Learn ----------------------------------------------------------------------------------


def test_iq_loss_equals_a_hand_computation():
    t = lambda *x: torch.tensor(x)  # noqa: E731
    args = dict(
        q_expert=t(1.0, 2.0),
        q_policy=t(0.5, -1.0),
        v_expert=t(3.0, 1.0),
        v_agent=t(2.0, 0.0),
        y_expert=t(0.5, 1.0),
        y_agent=t(1.0, 1.0),
        gamma=0.9,
        chi2_alpha=0.5,
    )
    # -E_E[Q - y] = -(0.5 + 1) / 2; chi^2: (0.25 + 1 + 0.25 + 4) / 4 / (4 * 0.5)
    softq, chi2 = -0.75, 0.6875
    loss, info = iq_loss(**args, value_loss="v0")  # (1 - gamma) E_E[V] = 0.1 * 2
    assert loss.item() == pytest.approx(softq + 0.2 + chi2)
    assert info["iq/chi2_loss"] == pytest.approx(chi2)
    loss, _ = iq_loss(**args, value_loss="value")  # E[V - y] = (2.5 + 0 + 1 - 1) / 4
    assert loss.item() == pytest.approx(softq + 0.625 + chi2)


def test_iqlearn_takes_the_releases_per_task_values_unless_set():
    method = get_method("iqlearn")
    ant = resolve(method.config(task="ant"), get_task("ant"))
    assert ant.value_loss == "value" and ant.temperature == 1e-3
    walker = resolve(method.config(task="walker2d", temperature=0.1), get_task("walker2d"))
    assert walker.value_loss == "v0" and walker.temperature == 0.1


def test_squashed_gaussian_log_prob_matches_torch_distributions():
    torch.manual_seed(0)
    actor = SquashedGaussianActor(5, 3, (16, 16), max_action=1.0, log_std_bounds=(-5.0, 2.0))
    obs = torch.randn(64, 5)
    actions, log_prob = actor.sample(obs, torch.Generator().manual_seed(0))
    mu, log_std = actor(obs)
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Normal(mu, log_std.exp()),
        [torch.distributions.TanhTransform(cache_size=1)],
    )
    u = torch.atanh(actions.clamp(-1 + 1e-6, 1 - 1e-6))
    expected = dist.log_prob(torch.tanh(u)).sum(-1)
    torch.testing.assert_close(log_prob, expected, rtol=1e-3, atol=1e-3)
    assert actions.abs().max() < 1.0 and log_std.min() >= -5.0 and log_std.max() <= 2.0


# --- smoke runs on real Hopper -----------------------------------------------------------------


SMALLER = {"td3.batch_size": 64, "hidden": (64, 64)}
"""Smaller learner batches and nets than the methods' own, to keep the smoke runs to seconds on a
shared 2-core machine (a scale never changes them)."""


@pytest.mark.parametrize(
    "name", ["pwil", "pwil-td3-states", "wdail", "iqlearn", "wdail-icvf", "iqlearn-icvf"]
)
def test_smoke_run_writes_a_complete_curve(tmp_path, hopper_expert, name):
    method = get_method(name)
    config = method.config("smoke", task="hopper", **SMALLER)
    out = run_method(method, config, tmp_path / name, progress=False)
    curve = pd.read_csv(out / "curve.csv")
    assert set(curve.columns) >= CURVE_COLUMNS
    assert curve["step"].tolist() == [0, 500, 1000, 1500]
    assert np.isfinite(curve[sorted(CURVE_COLUMNS)].to_numpy()).all()
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "complete" and status["steps"] == 1500
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["scale"] == "smoke"
    train = pd.read_csv(out / "train.csv")
    assert train["step"].between(1, 1500).all()
    if name == "pwil":  # the paper's setting: SAC, (s, a) atoms, expert rows in its batches
        assert train["train/reward"].between(0, 5).all() and "sac/critic_loss" in train
        assert saved["atoms"] == "state-action" and saved["expert_fraction"] == 0.5
        assert saved["target_entropy"] == -3.0  # -|A|, resolved for hopper
    elif name == "pwil-td3-states":
        assert train["train/reward"].between(0, 5).all() and "td3/critic_loss" in train
        assert saved["atoms"] == "state"
    elif name.startswith("wdail"):
        assert train["critic/updates"].max() == 6  # one per 250-step rollout
        assert "critic/gradient_penalty" in train and "train/value_loss" in train
        assert saved["ppo"]["learning_rate"] == 3e-4 and saved["reward_form"] == "exp"
    else:
        assert "iq/loss" in train and "actor/loss" in train
        assert saved["value_loss"] == "v0" and saved["temperature"] == 0.01  # hopper's


@pytest.mark.parametrize("name", ["wdail", "iqlearn"])
def test_subsampled_state_only_variants_run(tmp_path, hopper_expert, name):
    """Table 6's subsampled demonstrations (fewer pairs than a batch), and the state-only
    options, through the data layer's `subsample`."""
    method = get_method(name)
    state_only = {"wdail": {"critic.input": "state-pair"}, "iqlearn": {"expert_actions": False}}
    config = method.config(
        "smoke", subsample=10, total_steps=1000, eval_every=1000, **SMALLER, **state_only[name]
    )
    out = run_method(method, config, tmp_path / name, progress=False)
    assert json.loads((out / "status.json").read_text())["status"] == "complete"
