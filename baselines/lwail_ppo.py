"""LWAIL with SB3's PPO as the downstream learner (Table 7): the same encoder, critic and
pseudo-reward as LWAIL, PPO in place of TD3.

`PseudoRewardVecEnv` sits on the training VecEnv: each env step's reward becomes the current
critic's sigmoid(-f(phi(s), phi(s'))) (the true reward goes to `info["true_reward"]`, and the
Monitor below it still logs true episode returns), and each transition goes into a replay
buffer that holds just the critic's window, max(critic_starts, critic.update_every) pairs, so
`WassersteinReward.after_step` runs its own schedule unchanged: pretraining at critic_starts on
the pairs so far, then an update every update_every env steps on exactly the pairs since. The
paper gives no PPO settings for this ablation; PPO runs with SB3's defaults (`SB3_PPO`).
PPO trains on whole rollouts only: floor(total_steps / rollout_steps) of them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common.vec_env import VecEnv
from torch import Tensor

from baselines.common import (
    SB3_PPO,
    EvaluateOnRollouts,
    Evaluations,
    PPOConfig,
    TrainLog,
    TransitionVecEnv,
    check_ppo,
    make_ppo,
    make_venv,
)
from lwail.buffer import ReplayBuffer
from lwail.config import CriticConfig, EncoderConfig, RunConfig
from lwail.errors import UserError
from lwail.method import wasserstein_reward
from lwail.methods import Method, register
from lwail.progress import Progress
from lwail.rewards import WassersteinReward
from lwail.runs import Run, check_finite
from lwail.tasks import get_task


@dataclass(frozen=True)
class LWAILPPOConfig(RunConfig, EncoderConfig):
    """LWAIL + PPO (Table 7): LWAIL's encoder and critic fields, SB3 PPO as the learner."""

    critic: CriticConfig = field(default_factory=CriticConfig)
    """LWAIL's critic and its schedule (Table 3)."""
    critic_starts: int = 4000
    """Env step of the critic's pretraining, on the pairs gathered so far (LWAIL's
    learning_starts; here they are PPO's first transitions, not uniform random actions)."""
    ppo: PPOConfig = field(default_factory=lambda: SB3_PPO)
    """SB3 2.9's PPO defaults (the paper gives none): 2048 steps, minibatch 64, 10 epochs,
    lr 3e-4, gamma 0.99, GAE 0.95, clip 0.2, 64-64 tanh, one env."""


class PseudoRewardVecEnv(TransitionVecEnv):
    """Replace the env reward by `reward.pair_rewards(s, s')`, scored with the critic as it is
    when the step is taken; keep the true reward in `info["true_reward"]`; store every
    transition (time-limit ends are not terminal) and run the critic's schedule once per env
    transition, passing its update stats to `on_update(step, stats)`."""

    def __init__(
        self,
        venv: VecEnv,
        reward: WassersteinReward,
        buffer: ReplayBuffer,
        on_update: Callable[[int, dict[str, float]], None],
        device: torch.device | str,
    ) -> None:
        super().__init__(venv, buffer, device)
        self.reward, self.on_update = reward, on_update

    def learner_rewards(self, obs: Tensor, next_obs: Tensor, true: np.ndarray) -> np.ndarray:
        return self.reward.pair_rewards(obs, next_obs).cpu().numpy()

    def stored(self, step: int) -> None:
        stats = self.reward.after_step(step, self.buffer)
        if stats:
            self.on_update(step, stats)


def train_lwail_ppo(config: LWAILPPOConfig, run: Run, progress: bool = True) -> None:
    task = get_task(config.task)
    check_ppo(config.ppo, config.total_steps)
    if config.critic.update_every <= 0 or config.critic_starts <= 0:
        raise UserError("critic.update_every and critic_starts must be positive integers")
    reward = wasserstein_reward(config, task, config.critic_starts)
    window = max(config.critic_starts, config.critic.update_every)
    buffer = ReplayBuffer(task.obs_dim, task.act_dim, window, config.device)

    def on_update(step: int, stats: dict[str, float]) -> None:
        check_finite(stats, step, "critic update")
        run.log_train({"step": step, **stats})

    assert config.ppo.n_envs is not None and config.ppo.rollout_steps is not None
    venv = PseudoRewardVecEnv(
        make_venv(task, config.ppo.n_envs, config.seed), reward, buffer, on_update, config.device
    )
    learner = make_ppo(config.ppo, venv, config.seed, config.device)
    bar = Progress(config.total_steps, f"{task.name} s{config.seed}", progress)
    evaluations = Evaluations(
        config,
        task,
        run,
        bar,
        scorer=lambda o, n: reward.evaluation_stats(o.to(config.device), n.to(config.device)),
    )
    rollouts = config.total_steps // config.ppo.rollout_steps
    learner.set_logger(
        sb3_logger.Logger(None, [TrainLog(run, lambda: learner.num_timesteps, "PPO")])
    )
    run.begin()
    learner.learn(
        total_timesteps=rollouts * config.ppo.rollout_steps,
        callback=EvaluateOnRollouts(evaluations, config.eval_every),
    )
    learner.logger.dump(learner.num_timesteps)  # the last update's losses
    evaluations.sb3(learner.num_timesteps, learner.policy)
    evaluations.finish()


register(
    Method(
        "lwail-ppo",
        LWAILPPOConfig,
        train_lwail_ppo,
        "LWAIL with SB3's PPO in place of TD3 (Table 7)",
    )
)
