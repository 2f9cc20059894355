"""The off-policy training loop (Algorithm 1), one for every off-policy method: TD3 on whatever
reward source it is given (LWAIL and its variants, TD3 on the true reward, PWIL's reward on
TD3), PWIL's SAC on its mixed replay (`baselines.pwil`) and IQ-Learn (`baselines.iqlearn`).

What differs between them comes in through two seams:
- the `Learner`: how it explores and how it acts when evaluated, how it updates on a batch
  (TD3's `TD3Learner`, `baselines.sac.SACLearner`, `baselines.iqlearn.IQLearnLearner`);
- the `Replay`: how its batch is drawn from the seeds' buffers (`RelabelledReplay`: the plain
  buffer scored by the reward source; `baselines.pwil.MixedReplay`: expert rows in every
  batch; `baselines.iqlearn.ExpertAndAgentReplay`: an expert batch beside the agent's);
and a `Schedule`, the warm-up, update start, buffer and batch sizes each config names its own
way. The loop owns the rest, alike for all: env stepping, the uniform random warm-up actions,
terminated vs truncated (time-limit ends are not terminals: the learners bootstrap through
them), the non-finite checks, evaluations at step 0 and every `eval_every` steps, the progress
line, the train log and checkpoints.

The loop runs K seeds in lockstep: K = 1 for a plain run (`train_off_policy`, `train_single`),
or several TD3 seeds in one process (`train_off_policy_seeds`, `lwail train --seeds`), each with
its own env, noise, buffer, reward source and run folder: their buffers one tensor
(`lwail.fast.seed_buffers`), their TD3 updates stacked into one (`lwail.fast.stacked`). Its TD3
takes the hand-written gradients (`lwail.fast.backprop`).

A plain run saves a checkpoint after every evaluation and resumes from it when its folder
holds one (`lwail.checkpoint`); batched seeds do neither.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from lwail.checkpoint import env_state, load_checkpoint, restore_env, save_checkpoint
from lwail.config import OffPolicyConfig, RunConfig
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

BatchT = TypeVar("BatchT")
BatchT_contra = TypeVar("BatchT_contra", contravariant=True)
BatchT_co = TypeVar("BatchT_co", covariant=True)
Stats = Mapping[str, Tensor | float]
"""One update's stats for train.csv: floats, or 0-d tensors left on their device."""


@dataclass(frozen=True)
class Schedule:
    """The loop's settings that each method's config names its own way."""

    start_steps: int
    """Env steps acted uniformly at random before the learner acts."""
    learning_starts: int
    """The first env step the learner updates at (after storing its transition), then at
    every step."""
    buffer_size: int
    """Agent replay capacity (the run's step count, if fewer)."""
    batch_size: int
    """What the replay is asked for per update (`Replay.draw`)."""


class Learner(Protocol[BatchT_contra]):
    """What the loop trains, for each of its K seeds (K = 1 but for stacked TD3). `generators[k]`
    is seed k's torch generator: it draws the seed's replay samples and whatever noise its
    learner draws."""

    name: str
    """Names the learner in errors and train.csv checks ("TD3": "TD3 update")."""
    generators: list[torch.Generator]

    def act(self, k: int, obs: Tensor) -> Tensor:
        """Seed k's deterministic actions for (B, obs) or (obs,) observations (evaluation)."""
        ...

    def explore(self, obs: Tensor, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """(K, act): each seed's exploratory action for its own observation, row k of the
        (K, obs) `obs`, before the loop clips it to the bounds; `rngs[k]` is seed k's numpy
        generator (TD3's Gaussian noise)."""
        ...

    def update(self, batch: BatchT_contra) -> Sequence[Stats]:
        """One update of every seed on the batch the replay drew; each seed's stats."""
        ...


class Replay(Protocol[BatchT_co]):
    """How the loop draws the learner's batch from the seeds' replay buffers."""

    def draw(
        self, batch_size: int, generators: Sequence[torch.Generator]
    ) -> tuple[BatchT_co, list[Stats]]:
        """The learner's batch, seed k's drawn with `generators[k]`, and each seed's stats of it
        for train.csv (the mean reward the learner trains on, where it has one)."""
        ...


class Stateful(Protocol):
    """A learner's checkpointed state: networks, optimizers, counters, generator."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


ReplayFactory = Callable[[SeedBuffers, SeedRewards], Replay[BatchT]]
"""The method's replay on the loop's buffers and reward sources, made once they exist."""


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

    `watch` (benchmarks) times the loop's parts: env, act, reward, critic, td3 (the update).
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
    learner = TD3Learner(SingleAgent(agent), config.td3.exploration_noise * agent.max_action)
    with matmul_precision(config.matmul_precision):
        train_seeds(
            [config],
            td3_schedule(config),
            [reward],
            [run],
            learner,
            RelabelledReplay,
            progress,
            watch,
            env_wrapper,
            hook,
            checkpoints=agent,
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
    learner = TD3Learner(stacked, configs[0].td3.exploration_noise * stacked.max_action)
    with matmul_precision(configs[0].matmul_precision):
        train_seeds(
            configs,
            td3_schedule(configs[0]),
            rewards,
            runs,
            learner,
            RelabelledReplay,
            progress,
            watch,
        )
    return stacked


def train_single(
    config: RunConfig,
    schedule: Schedule,
    learner: Learner[BatchT],
    replay: ReplayFactory[BatchT],
    reward: RewardSource,
    run: Run,
    checkpoints: Stateful,
    progress: bool = True,
    env_wrapper: Callable[[gym.Env], gym.Env] | None = None,
) -> None:
    """One seed's run of another learner than TD3 (PWIL's SAC, IQ-Learn) on the loop, whose
    state `checkpoints` saves with the run's after every evaluation."""
    train_seeds(
        [config],
        schedule,
        [reward],
        [run],
        learner,
        replay,
        progress,
        env_wrapper=env_wrapper,
        checkpoints=checkpoints,
    )


def td3_schedule(config: OffPolicyConfig) -> Schedule:
    """The TD3 loop's warm-up (Table 3), buffer and batch."""
    return Schedule(
        start_steps=config.start_steps,
        learning_starts=config.learning_starts,
        buffer_size=config.td3.buffer_size,
        batch_size=config.td3.batch_size,
    )


class Agents(Protocol):
    """The TD3 learner(s) of the loop: one TD3, or K seeds stacked. `generators[k]` is seed k's
    generator, which draws its replay samples and its target-policy noise."""

    generators: list[torch.Generator]

    def act(self, k: int, obs: Tensor) -> Tensor:
        """Seed k's deterministic actions for (B, obs) or (obs,) observations (evaluation)."""
        ...

    def act_each(self, obs: Tensor) -> Tensor:
        """(K, act): each seed's deterministic action for its own observation, row k of the
        (K, obs) `obs` (the loop's acting, all seeds at once)."""
        ...

    def update(self, batch: Batch) -> list[dict[str, Tensor]]:
        """One TD3 update of every seed, seed k on row k of the (K, B, ...) `batch`."""
        ...


class SingleAgent:
    """One TD3 behind the `Agents` interface."""

    def __init__(self, agent: TD3) -> None:
        assert agent.generator is not None
        self.agent, self.generators = agent, [agent.generator]

    def act(self, k: int, obs: Tensor) -> Tensor:
        return self.agent.act(obs)

    def act_each(self, obs: Tensor) -> Tensor:
        return self.agent.act(obs[0])[None]

    def update(self, batch: Batch) -> list[dict[str, Tensor]]:
        return [self.agent.update(batch.member(0))]


class TD3Learner:
    """TD3 (one, or K seeds stacked) as the loop's `Learner`: it explores with its greedy action
    plus Gaussian noise of std `exploration_noise` x max_action, drawn from the seed's numpy
    generator."""

    name = "TD3"

    def __init__(self, agents: Agents, noise_scale: float) -> None:
        self.agents, self.generators, self.noise_scale = agents, agents.generators, noise_scale

    def act(self, k: int, obs: Tensor) -> Tensor:
        return self.agents.act(k, obs)

    def explore(self, obs: Tensor, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """The seeds' greedy actions in one call (one transfer each way), then each seed's
        noise."""
        greedy = self.agents.act_each(obs).cpu().numpy()
        return np.stack(
            [
                action + rng.normal(0.0, self.noise_scale, len(action))
                for action, rng in zip(greedy, rngs, strict=True)
            ]
        )

    def update(self, batch: Batch) -> Sequence[Stats]:
        return self.agents.update(batch)


class RelabelledReplay:
    """The plain replay: seed k's uniform sample of its own buffer, its rewards scored by seed
    k's reward source (LWAIL's critic; the env's reward as stored), as row k of a (K, B, ...)
    batch."""

    def __init__(self, buffers: SeedBuffers, sources: SeedRewards) -> None:
        self.buffers, self.sources = buffers, sources

    def draw(
        self, batch_size: int, generators: Sequence[torch.Generator]
    ) -> tuple[Batch, list[Stats]]:
        batch = self.buffers.sample(batch_size, generators)
        batch = dataclasses.replace(batch, rewards=self.sources.batch_rewards(batch))
        mean_rewards = batch.rewards.mean(-1)
        return batch, [{"train/reward": mean_rewards[k]} for k in range(len(generators))]


@dataclass
class Seed:
    """What one seed of the loop owns."""

    config: RunConfig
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
    configs: Sequence[RunConfig],
    schedule: Schedule,
    rewards: Sequence[RewardSource],
    runs: Sequence[Run],
    learner: Learner[BatchT],
    replay: ReplayFactory[BatchT],
    progress: bool = True,
    watch: Stopwatch | None = None,
    env_wrapper: Callable[[gym.Env], gym.Env] | None = None,
    on_evaluation: Callable[[int, int, dict[str, float]], None] | None = None,
    checkpoints: Stateful | None = None,
) -> None:
    """The loop of Algorithm 1 over K seeds in lockstep (K = 1 for a plain run). `checkpoints`:
    a plain run's learner state, whose run then saves a checkpoint after every evaluation and
    resumes from one (`save_seed`, `resume_seed`)."""
    watch = watch or Stopwatch()
    config = configs[0]
    task = get_task(config.task)
    device = torch.device(config.device)
    capacity = min(schedule.buffer_size, config.total_steps)
    buffers = SeedBuffers(len(configs), task.obs_dim, task.act_dim, capacity, device)
    sources = SeedRewards(rewards)
    batches = replay(buffers, sources)
    seeds = []
    for c, reward, run, buffer in zip(configs, rewards, runs, buffers.buffers, strict=True):
        env = task.make_env()
        env = env_wrapper(env) if env_wrapper is not None else env
        env.action_space.seed(c.seed)
        rng = np.random.default_rng(c.seed)
        stats_log = TrainStats(run, f"{learner.name} update")
        # the loop writes the progress line, once for all seeds
        evaluations = Evaluations(c, task, run, progress=None, scorer=scorer_on(reward, device))
        seeds.append(Seed(c, reward, run, env, rng, buffer, stats_log, evaluations, None))

    def policy(k: int) -> Callable[[np.ndarray], np.ndarray]:
        def act(obs: np.ndarray) -> np.ndarray:
            return learner.act(k, to_device(obs, device)).cpu().numpy()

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
        actions = choose_actions(seeds, step, schedule.start_steps, learner, device, watch)
        collect(seeds, buffers, sources, step, actions, watch)
        for seed in seeds:
            update_reward(seed, step, watch)
        if step >= schedule.learning_starts:
            with watch("reward"):
                batch, replay_stats = batches.draw(schedule.batch_size, learner.generators)
            with watch("td3"):
                infos = learner.update(batch)
            for seed, info, extra in zip(seeds, infos, replay_stats, strict=True):
                seed.stats_log.add({**info, **extra})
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


def save_seed(seed: Seed, learner: Stateful, step: int, stats: dict[str, float]) -> None:
    """A plain run's checkpoint after its evaluation at `step`, whose `stats` it will end with
    if no evaluation follows."""
    save_checkpoint(
        seed.run,
        step,
        seed.stats_log,
        {
            "evaluation": stats,
            "agent": learner.state_dict(),
            "buffer": seed.buffer.state_dict(),
            "reward": seed.reward.checkpoint(seed.buffer),
            "rng": seed.rng.bit_generator.state,
            "env": env_state(seed.env, seed.obs, seed.episode_return),  # type: ignore[arg-type]
        },
    )


def resume_seed(seed: Seed, learner: Stateful) -> int:
    """Restore a plain run from its folder's checkpoint; the step it was taken at."""
    state = load_checkpoint(seed.run, seed.stats_log)
    learner.load_state_dict(state["agent"])
    seed.buffer.load_state_dict(state["buffer"])
    seed.reward.restore(state["reward"], seed.buffer)
    seed.rng.bit_generator.state = state["rng"]
    seed.obs, seed.episode_return = restore_env(seed.env, state["env"], seed.config.seed)
    seed.evaluations.last = (state["step"], state["evaluation"])
    return state["step"]


def choose_actions(
    seeds: Sequence[Seed],
    step: int,
    start_steps: int,
    learner: Learner[Any],
    device: torch.device,
    watch: Stopwatch,
) -> list[np.ndarray]:
    """Each seed's action at env step `step`: uniform random during the warm-up (the first
    `start_steps`), then its learner's exploratory action, clipped to the bounds. The learner
    acts on all seeds' observations in one call (one transfer each way, however many seeds)."""
    low, high = seeds[0].env.action_space.low, seeds[0].env.action_space.high
    if step <= start_steps:
        return [seed.rng.uniform(low, high).astype(np.float32) for seed in seeds]
    with watch("act"):
        obs = np.stack([seed.obs for seed in seeds])  # type: ignore[arg-type]
        actions = learner.explore(to_device(obs, device), [seed.rng for seed in seeds])
        if not np.isfinite(actions).all():  # an update diverged: name its loss, not the env
            for seed in seeds:
                seed.stats_log.check(step)
            raise TrainingDiverged(
                step, f"the {learner.name} actor's action is nan ({learner.name} update)"
            )
        return [np.clip(action, low, high).astype(np.float32) for action in actions]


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
