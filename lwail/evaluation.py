"""The evaluation protocol shared by every method: deterministic episodes on their own env."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from lwail.tasks import Task

Policy = Callable[[np.ndarray], np.ndarray]
"""A deterministic policy: (obs,) observation -> (act,) action."""
PairScorer = Callable[[Tensor, Tensor], dict[str, float]]


def evaluate(
    policy: Policy,
    env: gym.Env,
    task: Task,
    episodes: int,
    seed: int,
    scorer: PairScorer | None = None,
) -> dict[str, float]:
    """Run `episodes` episodes, the first reset seeded `seed` so every evaluation starts from
    the same states; return mean/std return, D4RL score, length, reward per step and, through
    `scorer`, the learned reward's per-step mean over the visited (s, s') pairs."""
    returns, lengths, obs_seen, next_seen = [], [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed if episode == 0 else None)
        done, total, length = False, 0.0, 0
        while not done:
            next_obs, reward, terminated, truncated, _ = env.step(policy(obs))
            obs_seen.append(obs)
            next_seen.append(next_obs)
            total += float(reward)
            length += 1
            obs = next_obs
            done = terminated or truncated
        returns.append(total)
        lengths.append(length)
    scores = [task.normalized_score(r) for r in returns]
    stats = {
        "return": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "normalized_score": float(np.mean(scores)),
        "normalized_score_std": float(np.std(scores)),
        "episode_length": float(np.mean(lengths)),
        "true_reward_per_step": float(np.sum(returns) / np.sum(lengths)),
    }
    if scorer is not None:
        as_tensor = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32)  # noqa: E731
        stats.update(scorer(as_tensor(obs_seen), as_tensor(next_seen)))
    return stats
