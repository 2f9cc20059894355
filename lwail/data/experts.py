"""Expert datasets rolled out from a policy, recorded the way D4RL's expert data was."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from lwail.data.policies import Policy, load_policy
from lwail.data.store import Episode, datasets_root, make_episode, save_dataset
from lwail.errors import UserError
from lwail.memory import check_fits, dataset_parts
from lwail.tasks import Task


def rollout(
    env: gym.Env,
    policy: Policy,
    rng: np.random.Generator,
    action_noise: float = 0.0,
    seed: int | None = None,
) -> Episode:
    """One full episode (to termination or the time limit).

    `action_noise` is the std of Gaussian noise added to each action, in units of the action
    bound (half the range), before clipping to the bounds.
    """
    low, high = env.action_space.low, env.action_space.high
    scale = action_noise * (high - low) / 2
    obs, _ = env.reset(seed=seed)
    observations, actions, rewards = [obs], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy(obs)
        if action_noise > 0:
            action = np.clip(action + scale * rng.standard_normal(len(low)), low, high)
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
    steps = len(actions)
    last = np.arange(steps) == steps - 1
    return make_episode(observations, actions, rewards, last & terminated, last & ~terminated)


def record_expert(
    task: Task,
    policy_spec: str,
    episodes: int,
    deterministic: bool,
    seed: int,
    dataset_id: str | None = None,
    action_noise: float = 0.0,
    *,
    vecnormalize: str | Path | None = None,
    overwrite: bool = False,
    progress: bool = False,
) -> tuple[str, list[float]]:
    """Roll out `episodes` episodes of the policy and store them; returns (dataset id, returns).

    The default id is `lwail/<task>/expert-v0`. The first reset is seeded with `seed` (later ones
    continue the env's generator), as are the action noise and SB3's stochastic sampling.
    """
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}")
    if not math.isfinite(action_noise) or action_noise < 0:
        raise UserError(f"--noise must be a finite number >= 0, got {action_noise}")
    # an expert's episodes run to the time limit, and all of them are held until saved
    steps = task.max_episode_steps
    check_fits(f"{episodes} episodes of {steps} steps", dataset_parts(task, episodes * steps))
    policy = load_policy(policy_spec, task, deterministic, seed=seed, vecnormalize=vecnormalize)
    dataset_id = dataset_id or f"lwail/{task.name}/expert-v0"
    if (datasets_root() / dataset_id).exists() and not overwrite:  # before spending the rollouts
        raise UserError(f"dataset {dataset_id} already exists; choose another --id or --overwrite")
    torch.manual_seed(seed)  # SB3 samples stochastic actions from torch's global generator
    rng = np.random.default_rng(seed)
    env = task.make_env()
    recorded = []
    for i in tqdm(
        range(episodes), desc=f"expert {task.name}", unit="episode", disable=not progress
    ):
        recorded.append(rollout(env, policy, rng, action_noise, seed if i == 0 else None))
    env.close()

    returns = [ep.episode_return for ep in recorded]
    mean = float(np.mean(returns))
    metadata = {
        "kind": "expert",
        "policy": policy_spec,
        "algorithm": policy.algorithm,
        "episodes": episodes,
        "deterministic": deterministic,
        "action_noise": action_noise,
        "seed": seed,
        "returns": returns,
        "lengths": [len(ep) for ep in recorded],
        "mean_return": mean,
        "std_return": float(np.std(returns)),
        "normalized_score": task.normalized_score(mean),
        "how": "full episodes (to termination or the time limit) of the policy",
    }
    sampling = "deterministic" if deterministic else "stochastic"
    save_dataset(
        dataset_id,
        recorded,
        task,
        metadata,
        algorithm_name=policy.algorithm,
        description=f"{episodes} {sampling} episodes of {policy.algorithm} on {task.env_id}",
        overwrite=overwrite,
    )
    return dataset_id, returns
