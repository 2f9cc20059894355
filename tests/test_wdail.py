"""WDAIL (baselines/wdail.py), written from its paper and release: the critic, its gradient
penalty and reward forms, the rollout's deferred rewards, and what its smoke runs record."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
from helpers import smoke_config
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from baselines.common import make_ppo, make_venv
from baselines.wdail import (
    CriticOnRollout,
    DeferredRewardVecEnv,
    WDAILCriticConfig,
    state_features,
    wdail_critic,
)
from lwail.data.demonstrations import expert_demonstrations
from lwail.experiments.registry import get_method
from lwail.methods import run_method
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.critic import REWARD_FORMS, RewardTransform, critic_loss
from lwail.runs import Run
from lwail.tasks import get_task


def test_wdail_critic_separates_two_shifted_gaussians():
    torch.manual_seed(0)
    critic = wdail_critic(2, 2, WDAILCriticConfig(), "exp")  # D(s, a), 100-100 tanh
    optimizer = torch.optim.Adam(critic.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(0)
    expert, agent = torch.randn(256, 4) + 1.0, torch.randn(256, 4) - 1.0
    for _ in range(200):
        loss, info = critic_loss(critic, expert, agent, 10.0, generator, penalty="plain")
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert info["critic/d_expert"] > info["critic/d_agent"] + 1.0
    assert info["critic/wasserstein"] > 0.5  # tanh D well apart, the penalty kept it tame
    with torch.no_grad():
        d_expert, d_agent = critic(expert), critic(agent)
    for form in ("exp", "sigmoid", "identity", "softplus"):
        assert REWARD_FORMS[form](d_expert).mean() > REWARD_FORMS[form](d_agent).mean()


def test_wdail_gradient_penalty_vanishes_for_a_unit_lipschitz_linear_critic():
    critic = wdail_critic(1, 1, WDAILCriticConfig(hidden=()), "exp")  # D = w . (s, a) + b
    with torch.no_grad():
        critic.net[0].weight.copy_(torch.tensor([[0.6, 0.8]]))
    expert, agent = torch.randn(64, 2) + 1.0, torch.randn(64, 2)
    loss, info = critic_loss(critic, expert, agent, 10.0, penalty="plain")
    assert abs(info["critic/gradient_penalty"]) < 1e-10
    with torch.no_grad():
        expected = -(torch.tanh(critic(expert)).mean() - torch.tanh(critic(agent)).mean())
    assert loss.item() == pytest.approx(expected.item(), abs=1e-6)


def test_wdail_reward_forms():
    d = torch.tensor([-2.0, 0.0, 3.0])
    torch.testing.assert_close(RewardTransform("high", "exp")(d), d.exp())
    torch.testing.assert_close(RewardTransform("high", "identity")(d), d)
    softplus = RewardTransform("high", "softplus")(d)
    torch.testing.assert_close(softplus, -torch.log(1 - torch.sigmoid(d)))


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


@pytest.mark.parametrize("name", ["wdail", "wdail-icvf"])
def test_smoke_run_updates_the_critic_once_per_rollout(smoke_run, name):
    out = smoke_run(name)
    train = pd.read_csv(out / "train.csv")
    assert train["critic/updates"].max() == 6  # one per 250-step rollout
    assert "critic/gradient_penalty" in train and "train/value_loss" in train
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["ppo"]["learning_rate"] == 3e-4 and saved["reward_form"] == "exp"


def test_subsampled_state_pair_variant_runs(tmp_path, hopper_expert):
    """Table 6's subsampled demonstrations (fewer pairs than a batch), and the critic on state
    pairs, through the data layer's `subsample`."""
    config = smoke_config(
        "wdail", subsample=10, total_steps=1000, eval_every=1000, **{"critic.input": "state-pair"}
    )
    out = run_method(get_method("wdail"), config, tmp_path / "wdail", progress=False)
    assert json.loads((out / "status.json").read_text())["status"] == "complete"
