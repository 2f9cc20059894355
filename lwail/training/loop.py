"""The off-policy training loop: TD3 on whatever reward source it is given (Algorithm 1).

One loop serves LWAIL (the Wasserstein critic's pseudo-reward), TD3 on the true reward, TD3
on the sigmoid of the true reward and PWIL (whose reward an env wrapper computes). Time-limit
ends are not terminals: TD3 bootstraps through them. Evaluations at step 0 and every
`eval_every` steps.

The loop runs K seeds in lockstep: K = 1 for a plain run (`train_off_policy`), or several in
one process (`train_off_policy_seeds`, `lwail train --seeds`), each with its own env, noise,
buffer, reward source and run folder: their buffers one tensor (`lwail.fast.seed_buffers`), their
TD3 updates stacked into one (`lwail.fast.stacked`). Its TD3 takes the hand-written gradients
(`lwail.fast.backprop`).

A plain run saves a checkpoint after every evaluation and resumes from it when its folder
holds one (`lwail.checkpoint`); batched seeds do neither.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import gymnasium as gym
import numpy as np
import torch

from lwail.checkpoint import env_state, load_checkpoint, restore_env, save_checkpoint
from lwail.config import OffPolicyConfig
from lwail.fast.profiling import Stopwatch
from lwail.fast.scoring import SeedRewards
from lwail.fast.seed_buffers import SeedBuffers
from lwail.fast.stacked import StackedTD3
from lwail.progress import Progress
from lwail.rl.buffer import ReplayBuffer, to_device
from lwail.rl.rewards import TRUE_REWARD, RewardSource
from lwail.rl.td3 import TD3, Batch
from lwail.runs import Run, TrainingDiverged, TrainStats, check_finite
from lwail.tasks import get_task
from lwail.training.evaluation import Evaluations, scorer_on
from lwail.training.learner import make_agent, matmul_precision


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

    `watch` (benchmarks) times the loop's parts: env, act, reward, critic, td3.
    `env_wrapper` wraps the training env only (never the evaluation env): PWIL's wrapper
    replaces the reward by its own and keeps the true one in `info[TRUE_REWARD]`, which the
    logged training episode returns then count. `on_evaluation(step, stats, agent)` runs after
    each evaluation (the expert trainer keeps its best actor with it).

    The run saves its whole state after every evaluation (`<out>/checkpoint.pt`), and goes on
    from there if its folder holds a checkpoint of the same method and config (`Run.begin`).
    """
    agent = make_agent(config, hand_gradients=True)
    hook = (
        None if on_evaluation is None else lambda k, step, stats: on_evaluation(step, stats, agent)
    )
    single = SingleAgent(agent)
    with matmul_precision(config.matmul_precision):
        train_seeds(
            [config], [reward], [run], single, progress, watch, env_wrapper, hook, checkpoints=agent
        )
    return agent


def train_off_policy_seeds(
    configs: Sequence[OffPolicyConfig],
    rewards: Sequence[RewardSource],
    runs: Sequence[Run],
    progress: bool = True,
    watch: Stopwatch | None = None,
) -> StackedTD3:
    """Train the K seeds of `configs` (alike but for the seed) in one process: each seed has
    its own env, exploration noise, replay buffer, reward source and run folder, and their TD3
    updates run as one stacked update (`lwail.fast.stacked`). Seed k follows the same random streams
    as a separate run of `configs[k]`, so its results are that run's up to float rounding.

    No checkpoints: an interrupted batch starts over, and a seed's folder holding a plain run's
    checkpoint of the same config starts over too, the checkpoint deleted."""
    first = dataclasses.replace(configs[0], seed=0)
    if any(dataclasses.replace(c, seed=0) != first for c in configs):
        raise ValueError("batched seeds must share every config field but the seed")
    agents = [make_agent(c, hand_gradients=True) for c in configs]
    stacked = StackedTD3(agents, [agent.generator for agent in agents])  # type: ignore[misc]
    with matmul_precision(configs[0].matmul_precision):
        train_seeds(configs, rewards, runs, stacked, progress, watch)
    return stacked


class Agents(Protocol):
    """The TD3 learner(s) of the loop: one TD3, or K seeds stacked. `generators[k]` is seed k's
    generator, which draws its replay samples and its target-policy noise."""

    generators: list[torch.Generator]

    def act(self, k: int, obs: torch.Tensor) -> torch.Tensor:
        """Seed k's deterministic actions for (B, obs) or (obs,) observations (evaluation)."""
        ...

    def act_each(self, obs: torch.Tensor) -> torch.Tensor:
        """(K, act): each seed's deterministic action for its own observation, row k of the
        (K, obs) `obs` (the loop's acting, all seeds at once)."""
        ...

    def update(self, batch: Batch) -> list[dict[str, torch.Tensor]]:
        """One TD3 update of every seed, seed k on row k of the (K, B, ...) `batch`."""
        ...


class SingleAgent:
    """One TD3 behind the `Agents` interface."""

    def __init__(self, agent: TD3) -> None:
        assert agent.generator is not None
        self.agent, self.generators = agent, [agent.generator]

    def act(self, k: int, obs: torch.Tensor) -> torch.Tensor:
        return self.agent.act(obs)

    def act_each(self, obs: torch.Tensor) -> torch.Tensor:
        return self.agent.act(obs[0])[None]

    def update(self, batch: Batch) -> list[dict[str, torch.Tensor]]:
        return [self.agent.update(batch.member(0))]


@dataclass
class Seed:
    """What one seed of the loop owns."""

    config: OffPolicyConfig
    reward: RewardSource
    run: Run
    env: gym.Env
    rng: np.random.Generator
    buffer: ReplayBuffer
    stats_log: TrainStats
    evaluations: Evaluations
    obs: np.ndarray | None
    episode_return: float = 0.0


def train_seeds(
    configs: Sequence[OffPolicyConfig],
    rewards: Sequence[RewardSource],
    runs: Sequence[Run],
    agents: Agents,
    progress: bool = True,
    watch: Stopwatch | None = None,
    env_wrapper: Callable[[gym.Env], gym.Env] | None = None,
    on_evaluation: Callable[[int, int, dict[str, float]], None] | None = None,
    checkpoints: TD3 | None = None,
) -> None:
    """The loop of Algorithm 1 over K seeds in lockstep (K = 1 for a plain run). `checkpoints`:
    a plain run's TD3, whose run then saves a checkpoint after every evaluation and resumes from
    one (`save_seed`, `resume_seed`)."""
    watch = watch or Stopwatch()
    config = configs[0]
    task = get_task(config.task)
    device = torch.device(config.device)
    capacity = min(config.td3.buffer_size, config.total_steps)
    buffers = SeedBuffers(len(configs), task.obs_dim, task.act_dim, capacity, device)
    sources = SeedRewards(rewards)
    seeds = []
    for c, reward, run, buffer in zip(configs, rewards, runs, buffers.buffers, strict=True):
        env = task.make_env()
        env = env_wrapper(env) if env_wrapper is not None else env
        env.action_space.seed(c.seed)
        rng = np.random.default_rng(c.seed)
        stats_log = TrainStats(run, "TD3 update")
        # the loop writes the progress line, once for all seeds
        evaluations = Evaluations(c, task, run, progress=None, scorer=scorer_on(reward, device))
        seeds.append(Seed(c, reward, run, env, rng, buffer, stats_log, evaluations, None))
    max_action = float(seeds[0].env.action_space.high[0])

    def policy(k: int) -> Callable[[np.ndarray], np.ndarray]:
        def act(obs: np.ndarray) -> np.ndarray:
            return agents.act(k, to_device(obs, device)).cpu().numpy()

        return act

    policies = [policy(k) for k in range(len(seeds))]

    def evaluation(k: int, step: int) -> dict[str, float]:
        stats = seeds[k].evaluations(step, policies[k])
        if on_evaluation is not None:
            on_evaluation(k, step, stats)
        return stats

    resuming = [seed.run.begin(resumable=checkpoints is not None) for seed in seeds]
    if checkpoints is not None and resuming[0]:
        done = resume_seed(seeds[0], checkpoints)
    else:
        done = 0
        for k, seed in enumerate(seeds):
            evaluation(k, 0)
            seed.obs, _ = seed.env.reset(seed=seed.config.seed)
    label = f"s{config.seed}" if len(seeds) == 1 else f"seeds {configs[0].seed}-{configs[-1].seed}"
    bar = Progress(config.total_steps, f"{task.name} {label}", progress, done=done)
    for step in range(done + 1, config.total_steps + 1):
        watch.step(step)
        actions = choose_actions(seeds, step, agents, device, max_action, watch)
        collect(seeds, buffers, sources, step, actions, watch)
        for seed in seeds:
            update_reward(seed, step, watch)
        if step >= config.learning_starts:
            with watch("reward"):
                batch = buffers.sample(config.td3.batch_size, agents.generators)
                batch = dataclasses.replace(batch, rewards=sources.batch_rewards(batch))
            with watch("td3"):
                infos = agents.update(batch)
            mean_rewards = batch.rewards.mean(-1)
            for k, (seed, info) in enumerate(zip(seeds, infos, strict=True)):
                seed.stats_log.add({**info, "train/reward": mean_rewards[k]})
        for seed in seeds:
            seed.stats_log.step(step)

        if step % config.eval_every == 0 or step == config.total_steps:
            stats = [evaluation(k, step) for k in range(len(seeds))]
            if checkpoints is not None:
                save_seed(seeds[0], checkpoints, step, stats[0])
            bar.evaluated(step, mean_stats(stats))
        elif step % 100 == 0:
            bar.advance_to(step)
    bar.close()
    for seed in seeds:
        seed.reward.save(seed.run.out)
        seed.evaluations.finish()


def save_seed(seed: Seed, agent: TD3, step: int, stats: dict[str, float]) -> None:
    """A plain run's checkpoint after its evaluation at `step`, whose `stats` it will end with
    if no evaluation follows."""
    save_checkpoint(
        seed.run,
        step,
        seed.stats_log,
        {
            "evaluation": stats,
            "agent": agent.state_dict(),
            "buffer": seed.buffer.state_dict(),
            "reward": seed.reward.checkpoint(seed.buffer),
            "rng": seed.rng.bit_generator.state,
            "env": env_state(seed.env, seed.obs, seed.episode_return),  # type: ignore[arg-type]
        },
    )


def resume_seed(seed: Seed, agent: TD3) -> int:
    """Restore a plain run from its folder's checkpoint; the step it was taken at."""
    state = load_checkpoint(seed.run, seed.stats_log)
    agent.load_state_dict(state["agent"])
    seed.buffer.load_state_dict(state["buffer"])
    seed.reward.restore(state["reward"], seed.buffer)
    seed.rng.bit_generator.state = state["rng"]
    seed.obs, seed.episode_return = restore_env(seed.env, state["env"], seed.config.seed)
    seed.evaluations.last = (state["step"], state["evaluation"])
    return state["step"]


def choose_actions(
    seeds: Sequence[Seed],
    step: int,
    agents: Agents,
    device: torch.device,
    max_action: float,
    watch: Stopwatch,
) -> list[np.ndarray]:
    """Each seed's action at env step `step`: uniform random during the warm-up, then its
    policy's plus Gaussian exploration noise, clipped to the bounds. The policies act on all
    seeds' observations in one call (one transfer each way, however many seeds)."""
    low, high = seeds[0].env.action_space.low, seeds[0].env.action_space.high
    if step <= seeds[0].config.start_steps:
        return [seed.rng.uniform(low, high).astype(np.float32) for seed in seeds]
    with watch("act"):
        obs = np.stack([seed.obs for seed in seeds])  # type: ignore[arg-type]
        greedy = agents.act_each(to_device(obs, device)).cpu().numpy()
        if not np.isfinite(greedy).all():  # an update diverged: name its loss, not the env
            for seed in seeds:
                seed.stats_log.check(step)
            raise TrainingDiverged(step, "the TD3 actor's action is nan (TD3 update)")
        scale = seeds[0].config.td3.exploration_noise * max_action
        return [
            np.clip(action + seed.rng.normal(0.0, scale, len(low)), low, high).astype(np.float32)
            for seed, action in zip(seeds, greedy, strict=True)
        ]


def collect(
    seeds: Sequence[Seed],
    buffers: SeedBuffers,
    sources: SeedRewards,
    step: int,
    actions: Sequence[np.ndarray],
    watch: Stopwatch,
) -> None:
    """One env step of every seed with its action: store the K transitions (one write), let the
    reward sources see them, and end the episodes that ended."""
    with watch("env"):
        outcomes = [seed.env.step(a) for seed, a in zip(seeds, actions, strict=True)]
    next_obs = np.stack([outcome[0] for outcome in outcomes])
    env_rewards = np.array([outcome[1] for outcome in outcomes], dtype=np.float64)
    if not (np.all(np.isfinite(next_obs)) and np.all(np.isfinite(env_rewards))):
        raise TrainingDiverged(step, "the env returned a non-finite observation or reward")
    index = buffers.position
    obs_t, next_obs_t = buffers.add(
        np.stack([seed.obs for seed in seeds]),  # type: ignore[misc]
        np.stack(actions),
        env_rewards,
        next_obs,
        [outcome[2] for outcome in outcomes],
    )
    with watch("reward"):
        sources.observe(index, obs_t, next_obs_t)
    for seed, (obs, env_reward, terminated, truncated, info) in zip(seeds, outcomes, strict=True):
        seed.episode_return += float(info.get(TRUE_REWARD, env_reward))
        seed.obs = obs
        if terminated or truncated:
            seed.stats_log.episode(seed.episode_return)
            seed.episode_return = 0.0
            seed.obs, _ = seed.env.reset()


def update_reward(seed: Seed, step: int, watch: Stopwatch) -> None:
    """The seed's reward source updates itself when due (LWAIL: the critic, every
    `update_every` steps)."""
    with watch("critic"):
        update_info = seed.reward.after_step(step, seed.buffer)
    if update_info:
        check_finite(update_info, step, "critic update")
        seed.run.log_train({"step": step, **update_info})


def mean_stats(stats: Sequence[dict[str, float]]) -> dict[str, float]:
    """The seeds' evaluation stats averaged, for the progress line."""
    return {key: float(np.mean([s[key] for s in stats])) for key in stats[0]}
