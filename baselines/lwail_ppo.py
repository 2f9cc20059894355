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

Checkpoints: every evaluation at a rollout start, where every rollout before it has been
learned from, rewrites `<out>/checkpoint.pt` (`lwail.checkpoint`, weights-only; not
SB3's
`save` zip, which only unpickling reads): the PPO policy and optimizer, its counters and recent
episodes (`ppo_state`), and the last update's losses, not yet dumped (`pending_logs`); the
critic, its optimizer, schedule and generator, the critic's window of recent transitions and
the step count its schedule runs on (`PseudoRewardVecEnv.state_dict`); the curve and train
rows; torch's and numpy's global RNGs. The same command resumes at the next rollout: the curve
has every evaluation once, the rows before the checkpoint as they were, and the critic's
pretraining and updates at the steps an uninterrupted run has them. What differs from an
uninterrupted run: the VecEnv is rebuilt, so the episodes in progress at the checkpoint are cut
(their returns never logged; their pairs so far stay in the critic's window) and every env
starts a new one, its reset seeded seed + i as at the run's start; SB3's
`time/iterations`, `time/fps` and `time/time_elapsed` in train.csv count from the resume.
Every number after the checkpoint is therefore another draw of the same config, not the
uninterrupted run's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common.vec_env import VecEnv
from torch import Tensor

from baselines.common import (
    SB3_PPO,
    EvaluateOnRollouts,
    PPOConfig,
    TrainLog,
    TransitionVecEnv,
    check_ppo,
    learn_rollouts,
    make_ppo,
    make_venv,
    resume_ppo_run,
    save_ppo_checkpoint,
)
from lwail.algorithm import wasserstein_reward
from lwail.bounds import POSITIVE, FieldBounds, ScaleBudgets
from lwail.config import EncoderConfig, RunConfig
from lwail.errors import UserError
from lwail.methods import Method
from lwail.progress import Progress
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.critic import CriticConfig
from lwail.rl.rewards import WassersteinReward
from lwail.runs import Run, check_finite
from lwail.tasks import get_task
from lwail.training.evaluation import Evaluations, scorer_on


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

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {"smoke": {"critic_starts": 500}}
    FIELD_BOUNDS: ClassVar[FieldBounds] = {"critic_starts": POSITIVE}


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

    def state_dict(self) -> dict[str, Any]:
        """The critic's side: the transitions stored so far (its schedule's step), the window
        of recent ones its next update may reach back into, the reward source's state (critic,
        optimizer, schedule, generator; `WassersteinReward.checkpoint`)."""
        return {
            "steps": self.steps,
            "buffer": self.buffer.state_dict(),
            "reward": self.reward.checkpoint(self.buffer),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.steps = state["steps"]
        self.buffer.load_state_dict(state["buffer"])
        self.reward.restore(state["reward"], self.buffer)


def train_lwail_ppo(config: LWAILPPOConfig, run: Run, progress: bool = True) -> None:
    """LWAIL's critic and reward under one SB3 `learn`; evaluations at rollout starts
    (`EvaluateOnRollouts`), each saving a checkpoint, and after the last rollout; a folder
    holding a checkpoint resumes at the rollout after it (module doc: what differs)."""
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
    learner.set_logger(
        sb3_logger.Logger(None, [TrainLog(run, lambda: learner.num_timesteps, "PPO")])
    )
    state = resume_ppo_run(run, learner)
    if state is not None:
        venv.load_state_dict(state["pseudo_reward"])
    bar = Progress(
        config.total_steps, f"{task.name} s{config.seed}", progress, done=learner.num_timesteps
    )
    evaluations = Evaluations(
        config,
        task,
        run,
        bar,
        scorer=scorer_on(reward, torch.device(config.device)),
    )

    def checkpoint(step: int) -> None:
        save_ppo_checkpoint(run, step, learner, pseudo_reward=venv.state_dict())

    learn_rollouts(
        learner,
        config.total_steps,
        config.ppo.rollout_steps,
        EvaluateOnRollouts(
            evaluations,
            config.eval_every,
            checkpoint,
            evaluated=None if state is None else state["step"],
        ),
    )
    evaluations.sb3(learner.num_timesteps, learner.policy)
    evaluations.finish()


METHODS = (
    Method(
        "lwail-ppo",
        LWAILPPOConfig,
        train_lwail_ppo,
        "LWAIL with SB3's PPO in place of TD3 (Table 7)",
    ),
)
