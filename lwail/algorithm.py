"""LWAIL, Algorithm 1 of the paper, top to bottom (docs/algorithm.md says where each line and
hyperparameter comes from).

    1. expert pairs (s, s') from one demonstration      `lwail.data.demonstrations`
    2. a frozen phi: ICVF, pretrained on random data     `lwail.rl.icvf`, `lwail.training.encoders`
    3. a critic f on (phi(s), phi(s')), its loss and GP  `lwail.rl.critic`
    4. f's schedule and the pseudo-reward                `WassersteinReward` (`lwail.rl.rewards`)
       r(s, s') = sigmoid(-f(phi(s), phi(s')))
    5. TD3 on r, one update per env step                 `lwail.rl.td3`

`train_reference` below is the whole loop in one function, on a plain replay buffer and
autograd's TD3, for reading: it is the definition. `lwail train lwail` runs the fast path
(`lwail.fast`: rewards cached by buffer position, TD3's gradients written out, K seeds in
lockstep, checkpoints), which a test holds to the same curve (tests/test_lwail.py) and which is
faster (bench/reference_loop.py).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from lwail.config import LWAILConfig
from lwail.data.demonstrations import demonstrations_for
from lwail.envs.maze2d import layout_of_env
from lwail.fast.scoring import CachedRewards
from lwail.methods import Method
from lwail.progress import Progress
from lwail.rl.buffer import ReplayBuffer, to_device
from lwail.rl.rewards import RewardSource, WassersteinReward
from lwail.rl.td3 import TD3
from lwail.runs import Run, TrainStats
from lwail.tasks import Task, get_task
from lwail.training.encoders import encoder_for
from lwail.training.evaluation import Evaluations, scorer_on
from lwail.training.learner import make_agent
from lwail.training.loop import train_off_policy


def wasserstein_reward(config: Any, task: Task, learning_starts: int) -> WassersteinReward:
    """Lines 1-4 from a config with RunConfig's and EncoderConfig's fields and `critic`: the
    expert pairs, the frozen encoder, a fresh critic. Shared by LWAIL and LWAIL+PPO (Table 7),
    so the two differ only in the learner."""
    demos = demonstrations_for(config, task)
    return WassersteinReward(
        encoder=encoder_for(config, task),
        config=config.critic,
        expert_obs=demos.observations,
        expert_next_obs=demos.next_observations,
        learning_starts=learning_starts,
        device=config.device,
        generator=torch.Generator(device=config.device).manual_seed(config.seed + 1),
        maze=layout_of_env(task.env_id),  # a maze2d task's: its run saves the heat map
    )


def train_reference(config: LWAILConfig, run: Run, progress: bool = True) -> TD3:
    """Algorithm 1 as one plain loop: one seed, the pseudo-reward of every replay batch computed
    from its states. Fills `run` as `lwail train` does, without checkpoints."""
    task = get_task(config.task)
    device = torch.device(config.device)
    reward = wasserstein_reward(config, task, config.learning_starts)  # lines 1-4
    agent = make_agent(config)  # line 5's TD3 (autograd): actor, twin Q, their targets
    env = task.make_env()
    env.action_space.seed(config.seed)
    rng = np.random.default_rng(config.seed)  # exploration: warm-up actions and noise
    capacity = min(config.td3.buffer_size, config.total_steps)
    buffer = ReplayBuffer(task.obs_dim, task.act_dim, capacity, device)
    train_log = TrainStats(run, "TD3 update")
    low, high = env.action_space.low, env.action_space.high
    noise_std = config.td3.exploration_noise * float(high[0])

    bar = Progress(config.total_steps, f"{task.name} s{config.seed} reference", progress)
    evaluations = Evaluations(config, task, run, bar, scorer=scorer_on(reward, device))

    def policy(obs: np.ndarray) -> np.ndarray:  # deterministic, for evaluation
        return agent.act(to_device(obs, device)).cpu().numpy()

    run.begin()
    evaluations(0, policy)
    obs, _ = env.reset(seed=config.seed)
    episode_return = 0.0
    for step in range(1, config.total_steps + 1):
        # Act: uniform random during the warm-up, then the actor plus Gaussian noise.
        if step <= config.start_steps:
            action = rng.uniform(low, high).astype(np.float32)
        else:
            greedy = agent.act(to_device(obs, device)).cpu().numpy()
            action = np.clip(greedy + rng.normal(0.0, noise_std, len(low)), low, high)
            action = action.astype(np.float32)
        next_obs, env_reward, terminated, truncated, _ = env.step(action)
        # The env's reward is stored for the logs only; TD3 never sees it. A time limit
        # (truncated) is not a terminal: TD3 bootstraps through it.
        buffer.add(obs, action, float(env_reward), next_obs, terminated)
        episode_return += float(env_reward)
        obs = next_obs
        if terminated or truncated:
            train_log.episode(episode_return)
            episode_return = 0.0
            obs, _ = env.reset()

        # The critic's schedule: pretraining on the warm-up's pairs at `learning_starts`, then
        # every `update_every` steps on the pairs gathered since, against expert pairs.
        critic_stats = reward.after_step(step, buffer)
        if critic_stats:
            run.log_train({"step": step, **critic_stats})

        # TD3 on a replay batch scored by the current critic: r = sigmoid(-f(phi(s), phi(s'))).
        if step >= config.learning_starts:
            batch = buffer.sample(config.td3.batch_size, agent.generator)
            batch = dataclasses.replace(
                batch, rewards=reward.pair_rewards(batch.obs, batch.next_obs)
            )
            train_log.add({**agent.update(batch), "train/reward": batch.rewards.mean()})
        train_log.step(step)

        if step % config.eval_every == 0 or step == config.total_steps:
            evaluations(step, policy)
        elif step % 100 == 0:
            bar.advance_to(step)
    reward.save(run.out)
    evaluations.finish()
    return agent


def lwail_reward(config: LWAILConfig, run: Run) -> RewardSource:
    """The fast loop's reward source for one run: with a frozen encoder, its embeddings and
    rewards cached by buffer position (`lwail.fast.scoring`)."""
    reward = wasserstein_reward(config, get_task(config.task), config.learning_starts)
    if not config.cache_embeddings or reward.online_encoder is not None:
        return reward
    return CachedRewards(reward, capacity=min(config.td3.buffer_size, config.total_steps))


def train_lwail(config: LWAILConfig, run: Run, progress: bool = True) -> None:
    """What `lwail train lwail` runs: Algorithm 1 on the fast loop."""
    train_off_policy(config, lwail_reward(config, run), run, progress)


METHODS = (
    Method(
        "lwail",
        LWAILConfig,
        train_lwail,
        "LWAIL: ICVF embedding, Wasserstein critic, sigmoid pseudo-reward, TD3 (Algorithm 1)",
        reward=lwail_reward,
    ),
    # Table 5's embedding ablations: the same method, only the encoder differs.
    *(
        Method(
            name,
            LWAILConfig,
            train_lwail,
            f"LWAIL with {what} (Table 5)",
            {"encoder": encoder},
            reward=lwail_reward,
        )
        for name, encoder, what in (
            (
                "lwail-pwdice",
                "pwdice",
                "PW-DICE's contrastive embedding, pretrained on random data",
            ),
            ("lwail-curl", "curl", "CURL's contrastive embedding, trained online during RL"),
            ("lwail-noemb", "none", "no embedding: the critic sees raw states"),
        )
    ),
)
"""LWAIL and its Table 5 ablations, as `lwail.experiments.registry` lists them."""
