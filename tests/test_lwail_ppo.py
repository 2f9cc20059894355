"""LWAIL's reward under PPO (baselines/lwail_ppo.py): the wrapper that scores each env step's
pair, the critic's schedule in a smoke run, and its determinism."""

from __future__ import annotations

import copy
import json

import numpy as np
import pandas as pd
import torch
from helpers import smoke_config, timeless_curve

from baselines.common import make_venv
from baselines.lwail_ppo import PseudoRewardVecEnv
from lwail.experiments.registry import get_method
from lwail.methods import run_method
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.critic import CriticConfig, pseudo_reward
from lwail.rl.embedding import Identity
from lwail.rl.rewards import WassersteinReward
from lwail.tasks import get_task


def test_smoke_run_scores_pseudo_rewards_in_0_1_and_keeps_the_critics_schedule(smoke_run):
    out = smoke_run("lwail-ppo")
    assert pd.read_csv(out / "curve.csv")["pseudo_reward"].between(0, 1).all()
    train = pd.read_csv(out / "train.csv")
    assert train["critic/updates"].max() == 3  # pretraining at 500, updates at 1000, 1500
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["ppo"]["learning_rate"] == 3e-4  # SB3's default, nothing left to resolve


def test_same_seed_gives_the_same_curve(tmp_path, smoke_run):
    method = get_method("lwail-ppo")
    again = run_method(method, smoke_config("lwail-ppo"), tmp_path / "again", progress=False)
    pd.testing.assert_frame_equal(timeless_curve(smoke_run("lwail-ppo")), timeless_curve(again))


def test_pseudo_reward_wrapper_scores_pairs_and_keeps_the_true_reward():
    task = get_task("hopper")
    expert = np.random.default_rng(0).normal(0, 1, (50, 11)).astype(np.float32)
    reward = WassersteinReward(
        encoder=Identity(11),
        config=CriticConfig(update_every=40, pretrain_steps=2, update_steps=2),
        expert_obs=expert,
        expert_next_obs=expert,
        learning_starts=40,
        device="cpu",
        generator=torch.Generator().manual_seed(0),
    )
    buffer = ReplayBuffer(11, 3, 40, "cpu")
    updates: list[int] = []
    venv = PseudoRewardVecEnv(
        make_venv(task, 2, seed=0), reward, buffer, lambda step, _: updates.append(step), "cpu"
    )
    obs = venv.reset()
    rng = np.random.default_rng(0)
    episodes_ended = 0
    for _ in range(100):  # 200 transitions: Hopper falls within them under random actions
        venv.step_async(rng.uniform(-1, 1, (2, 3)).astype(np.float32))
        critic = copy.deepcopy(reward.critic)  # the critic before this step's update, if any
        next_obs, rewards, dones, infos = venv.step_wait()
        true_next = np.array(
            [
                info["terminal_observation"] if done else o
                for o, done, info in zip(next_obs, dones, infos, strict=True)
            ]
        )
        with torch.no_grad():
            pair = (torch.as_tensor(x, dtype=torch.float32) for x in (obs, true_next))
            expected = pseudo_reward(critic, *pair)
        np.testing.assert_allclose(rewards, expected.numpy(), rtol=1e-5, atol=1e-6)
        assert all("true_reward" in info for info in infos)
        episodes_ended += int(dones.sum())
        recent_obs, recent_next = buffer.recent(2)
        np.testing.assert_allclose(recent_next.numpy(), true_next, rtol=1e-6)
        np.testing.assert_allclose(recent_obs.numpy(), obs, rtol=1e-6)
        obs = next_obs
    assert updates == [40, 80, 120, 160, 200] and buffer.added == 200 and episodes_ended > 0
