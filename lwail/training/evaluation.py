"""The evaluation protocol shared by every method and loop: deterministic episodes on their own
env, the first reset seeded seed + 100, each evaluation one row of the run's curve."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.policies import BasePolicy
from torch import Tensor

from lwail.config import RunConfig
from lwail.progress import Progress
from lwail.rl.rewards import RewardSource
from lwail.runs import Run, check_finite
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
    the same states; return mean/std return, D4RL score, length, reward per step, the squared
    action norm per step (what MuJoCo's control cost charges, times its weight) and, through
    `scorer`, the learned reward's per-step mean over the visited (s, s') pairs."""
    returns, lengths, obs_seen, next_seen = [], [], [], []
    action_square = 0.0
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed if episode == 0 else None)
        done, total, length = False, 0.0, 0
        while not done:
            action = policy(obs)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            action_square += float(np.sum(np.square(action)))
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
        "action_square_per_step": action_square / float(np.sum(lengths)),
    }
    if scorer is not None:
        as_tensor = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32)  # noqa: E731
        stats.update(scorer(as_tensor(obs_seen), as_tensor(next_seen)))
    return stats


class Evaluations:
    """The run's evaluations: evaluate, NaN-check, log the curve row, report progress."""

    def __init__(
        self,
        config: RunConfig,
        task: Task,
        run: Run,
        progress: Progress | None,
        scorer: PairScorer | None = None,
        obs_filter: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        """`progress`: the bar each evaluation writes its line to (None: the caller writes it,
        as the K-seed loop does with the seeds' mean). `obs_filter` maps the env's observation
        to what an SB3 policy takes (WDAIL's VecNormalize statistics); the scorer still sees
        raw observations."""
        self.config, self.task, self.run, self.progress = config, task, run, progress
        self.scorer, self.obs_filter = scorer, obs_filter
        self.env = task.make_env()
        self.last: tuple[int, dict[str, float]] | None = None

    def __call__(self, step: int, policy: Callable[[Any], Any]) -> dict[str, float]:
        stats = evaluate(
            policy,
            self.env,
            self.task,
            self.config.eval_episodes,
            seed=self.config.seed + 100,
            scorer=self.scorer,
        )
        check_finite(stats, step, "evaluation")
        self.run.log_eval({"step": step, **stats})
        if self.progress is not None:
            self.progress.evaluated(step, stats)
        self.last = (step, stats)
        return stats

    def sb3(self, step: int, policy: BasePolicy) -> dict[str, float]:
        """Evaluate an SB3 policy's deterministic actions; its train/eval mode is restored after
        (BC's RunningNorm would otherwise stop updating once `predict` set eval mode)."""
        prepare = self.obs_filter or (lambda obs: obs)
        training = policy.training
        try:
            return self(step, lambda obs: policy.predict(prepare(obs), deterministic=True)[0])
        finally:
            policy.set_training_mode(training)

    def finish(self) -> None:
        """End the run with the last evaluation as its result, at the true step count."""
        assert self.last is not None, "no evaluation ran"
        step, stats = self.last
        if self.progress is not None:
            self.progress.close()
        self.run.finish(
            final_return=stats["return"],
            final_normalized_score=stats["normalized_score"],
            steps=step,
        )


def scorer_on(reward: RewardSource, device: torch.device) -> PairScorer:
    """The reward's evaluation stats of the (host) evaluation pairs, computed on `device`."""
    return lambda obs, next_obs: reward.evaluation_stats(obs.to(device), next_obs.to(device))
