"""The off-policy loop's hooks (lwail/training/loop.py): an env wrapper on the training env only."""

from __future__ import annotations

import gymnasium as gym

from lwail.config import OffPolicyConfig
from lwail.rl.rewards import TRUE_REWARD, EnvReward
from lwail.runs import Run
from lwail.training.loop import train_off_policy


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
