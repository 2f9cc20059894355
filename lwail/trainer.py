"""The off-policy training loop: TD3 on whatever reward source it is given (Algorithm 1).

One loop serves LWAIL (the Wasserstein critic's pseudo-reward), TD3 on the true reward, TD3
on the sigmoid of the true reward and PWIL (whose reward an env wrapper computes). Time-limit
ends are not terminals: TD3 bootstraps through them. Evaluations at step 0 and every
`eval_every` steps.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch

from lwail.buffer import ReplayBuffer
from lwail.config import OffPolicyConfig
from lwail.evaluation import evaluate
from lwail.profiling import Stopwatch
from lwail.progress import Progress
from lwail.rewards import RewardSource
from lwail.runs import Run, TrainingDiverged, TrainStats, check_finite
from lwail.tasks import get_task
from lwail.td3 import TD3

TRUE_REWARD = "true_reward"
"""The info key where an env wrapper that replaces the reward keeps the env's own."""


def train_off_policy(
    config: OffPolicyConfig,
    reward: RewardSource,
    run: Run,
    progress: bool = True,
    watch: Stopwatch | None = None,
    env_wrapper: Callable[[gym.Env], gym.Env] | None = None,
    on_evaluation: Callable[[int, dict[str, float], TD3], None] | None = None,
) -> TD3:
    """Train TD3 for `config.total_steps` env steps on `reward`; log into `run`.

    `watch` (benchmarks) times the loop's parts: env, act, reward, critic, relabel, td3.
    `env_wrapper` wraps the training env only (never the evaluation env): PWIL's wrapper
    replaces the reward by its own and keeps the true one in `info[TRUE_REWARD]`, which the
    logged training episode returns then count. `on_evaluation(step, stats, agent)` runs after
    each evaluation (the expert trainer keeps its best actor with it).
    """
    watch = watch or Stopwatch()
    task = get_task(config.task)
    device = torch.device(config.device)
    torch.manual_seed(config.seed)
    generator = torch.Generator(device=device).manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    env, eval_env = task.make_env(), task.make_env()
    if env_wrapper is not None:
        env = env_wrapper(env)
    env.action_space.seed(config.seed)
    low, high = env.action_space.low, env.action_space.high
    max_action = float(high[0])
    agent = TD3(
        obs_dim=task.obs_dim,
        act_dim=task.act_dim,
        max_action=max_action,
        config=config.td3,
        device=device,
        generator=generator,
    )
    buffer = ReplayBuffer(
        task.obs_dim, task.act_dim, min(config.td3.buffer_size, config.total_steps), device
    )
    eager = reward.learned and config.relabel == "eager"

    def policy(obs: np.ndarray) -> np.ndarray:
        obs_t = torch.as_tensor(obs, dtype=torch.float32, device=device)
        return agent.act(obs_t).cpu().numpy()

    def evaluation(step: int) -> dict[str, float]:
        stats = evaluate(
            policy,
            eval_env,
            task,
            config.eval_episodes,
            seed=config.seed + 100,
            scorer=lambda o, n: reward.evaluation_stats(o.to(device), n.to(device)),
        )
        check_finite(stats, f"evaluation at step {step}")
        run.log_eval({"step": step, **stats})
        if on_evaluation is not None:
            on_evaluation(step, stats, agent)
        return stats

    run.begin()
    stats = evaluation(0)
    stats_log = TrainStats(run, "TD3 update")
    obs, _ = env.reset(seed=config.seed)
    episode_return = 0.0
    bar = Progress(config.total_steps, f"{task.name} s{config.seed}", progress)
    for step in range(1, config.total_steps + 1):
        watch.step(step)
        if step <= config.start_steps:
            action = rng.uniform(low, high).astype(np.float32)
        else:
            noise = rng.normal(0.0, config.td3.exploration_noise * max_action, task.act_dim)
            with watch("act"):
                action = np.clip(policy(obs) + noise, low, high).astype(np.float32)
        with watch("env"):
            next_obs, env_reward, terminated, truncated, info = env.step(action)
        if not (np.all(np.isfinite(next_obs)) and math.isfinite(env_reward)):
            raise TrainingDiverged(f"the env returned a non-finite observation at step {step}")
        obs_t = torch.as_tensor(obs, dtype=torch.float32, device=device)[None]
        next_obs_t = torch.as_tensor(next_obs, dtype=torch.float32, device=device)[None]
        learned = 0.0
        if eager:  # the straightforward path: score each transition as it is collected
            learned = reward.pair_rewards(obs_t, next_obs_t).item()
        with watch("reward"):
            reward.observe(buffer.position, obs_t, next_obs_t)
        buffer.add(obs, action, env_reward, next_obs, terminated, learned)
        episode_return += float(info.get(TRUE_REWARD, env_reward))
        obs = next_obs
        if terminated or truncated:
            stats_log.episode(episode_return)
            episode_return = 0.0
            obs, _ = env.reset()

        with watch("critic"):
            update_info = reward.after_step(step, buffer)
        if update_info:
            check_finite(update_info, f"critic update at step {step}")
            run.log_train({"step": step, **update_info})
            if eager:
                with watch("relabel"):
                    buffer.relabel(reward.pair_rewards)

        if step >= config.learning_starts:
            with watch("reward"):
                batch = buffer.sample(config.td3.batch_size, generator, learned=eager)
                if not eager:
                    batch = dataclasses.replace(batch, rewards=reward.batch_rewards(batch))
            with watch("td3"):
                info = agent.update(batch)
            stats_log.add({**info, "train/reward": batch.rewards.mean().item()})
        stats_log.step(step)

        if step % config.eval_every == 0 or step == config.total_steps:
            stats = evaluation(step)
            bar.evaluated(step, stats)
        elif step % 100 == 0:
            bar.advance_to(step)
    bar.close()
    save = getattr(reward, "save", None)
    if save is not None:
        save(run.out)
    run.finish(
        final_return=stats["return"],
        final_normalized_score=stats["normalized_score"],
        steps=config.total_steps,
    )
    return agent
