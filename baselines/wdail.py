"""WDAIL (Zhang et al. 2020, "Wasserstein Distance guided Adversarial Imitation Learning"), and
WDAIL on frozen ICVF embeddings (Table 8), with SB3's PPO as the generator.

As the release (mingzhangPHD/Adversarial-Imitation-Learning, `WDAIL/ppo_wdail_BL`) runs it:
- critic D: MLP 100-100 tanh, scalar out, Adam lr 1e-3, on (s, a) with s normalized by the
  generator's running observation statistics (expert states by the same statistics);
- loss -(E_E[tanh D] - E_pi[tanh D]) + 10 * GP; D is pushed up on the expert. D is LWAIL's
  critic class and loss (`lwail.rl.critic`; `wdail_critic`): tanh layers, the expert's side
  high, and the plain penalty (`gradient_penalty`, autograd through the input);
- after each PPO rollout, `critic.warmup_steps` (100) minibatch steps for the first
  `critic.warmup_rollouts` (9) rollouts, then `critic.steps` (5), each on 128 of the rollout's
  pairs against 128 expert pairs; then the whole rollout is rewarded with the updated critic,
  exp(D) by default, and PPO computes its advantages from those rewards;
- PPO (pytorch-a2c-ppo-acktr's): 2048 steps, lr 3e-4 decayed linearly to 0, 10 epochs,
  32 minibatches (64 pairs), clip 0.2, gamma 0.99, GAE 0.95, 64-64 tanh, no entropy bonus,
  observations normalized (VecNormalize, clip 10) with statistics frozen after 10 rollouts.

How it sits on SB3: the training VecEnv is Monitor (true returns) -> `DeferredRewardVecEnv`
(records each raw transition, returns reward 0 so the true reward never reaches PPO) ->
VecNormalize. `CriticOnRollout`, at the rollout's end, trains the critic on the recorded
transitions, adds the critic's rewards to the rollout buffer (which holds only SB3's
time-limit bootstrap terms so far) and recomputes returns and advantages. The recording is
LWAIL+PPO's (`TransitionVecEnv`, shared); its per-step reward does not fit, since it scores a
step with the critic as it was before the update, WDAIL with the critic updated on that very
rollout.

Checkpoints (WDAIL, WDAIL on ICVF): every evaluation at a rollout start, where every rollout
before it has been learned from, rewrites `<out>/checkpoint.pt` (`lwail.checkpoint`,
weights-only; not SB3's `save` zip or VecNormalize's pickle, which only unpickling reads): the
PPO policy and optimizer, its counters and recent episodes (`ppo_state`), and the last update's
losses, not yet dumped (`pending_logs`); the critic, its Adam and generator, the rollout count
that sets its warm-up and the observation freeze, the observation statistics and whether they
still update (`CriticOnRollout.state_dict`); the curve and train rows; torch's and numpy's
global RNGs. The same command resumes at the next rollout, and one `learn` goes on to the same
budget, its learning rate decaying from where it was. The curve has every evaluation once and
the rows before the checkpoint as they were. What differs from an uninterrupted run: the VecEnv
is rebuilt, so the episodes in progress at the checkpoint are cut (their returns never
logged) and every env starts a new one, its reset seeded seed + i as at the run's start (their
first observations join the statistics, if these still update); SB3's `time/iterations`,
`time/fps` and `time/time_elapsed` in train.csv count from the resume. Every number after the
checkpoint is therefore another draw of the same config, not the uninterrupted run's.

Deviations, all small: SB3's PPO value loss (vf_coef * MSE, unclipped) differs from the
release's 0.5 * vf_coef * max(clipped, unclipped) squared error; the critic sees the executed
(clipped) actions and states normalized by the statistics at update time (the release: the
sampled actions, statistics at collection time); expert pairs are drawn without replacement,
tiled when the expert set is smaller than a batch (the release would fail on 1 subsampled
trajectory).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
import torch
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from torch import Tensor, nn

from baselines.common import (
    SB3_PPO,
    EvaluateOnRollouts,
    PPOConfig,
    TrainLog,
    TransitionVecEnv,
    check_ppo,
    draw_indices,
    learn_rollouts,
    make_ppo,
    make_venv,
    resume_ppo_run,
    save_ppo_checkpoint,
)
from lwail.bounds import NON_NEGATIVE, POSITIVE, FieldBounds, ScaleBudgets
from lwail.config import EncoderConfig, RunConfig
from lwail.data.demonstrations import Demonstrations, demonstrations_for
from lwail.errors import UserError
from lwail.methods import Method
from lwail.progress import Progress
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.critic import (
    REWARD_FORMS,
    Critic,
    InputForm,
    RewardForm,
    RewardTransform,
    critic_loss,
)
from lwail.rl.embedding import embed
from lwail.runs import Run, check_finite
from lwail.tasks import get_task
from lwail.training.encoders import encoder_for
from lwail.training.evaluation import Evaluations

CriticInput = Literal["state-action", "state-pair"]
INPUT_FORMS: dict[CriticInput, InputForm] = {"state-action": "state-action", "state-pair": "concat"}
"""The critic's input form (`lwail.rl.critic.pair_input`) of each `WDAILCriticConfig.input`."""


@dataclass(frozen=True)
class WDAILCriticConfig:
    """WDAIL's critic D and its schedule (the release's Discriminator and gailLearning loop)."""

    hidden: tuple[int, ...] = (100, 100)
    """Hidden sizes, tanh (the release's hidden 100)."""
    lr: float = 1e-3
    """Adam's default lr (the release constructs Adam without one)."""
    gp_coef: float = 10.0
    batch_size: int = 128
    """Agent and expert pairs per critic step (gail_batch_size)."""
    steps: int = 5
    """Critic steps per rollout after the warm-up (gail_epoch)."""
    warmup_steps: int = 100
    """Critic steps per rollout during the warm-up (gail_pre_epoch)."""
    warmup_rollouts: int = 9
    """Rollouts that get the warm-up steps (the release: updates 1 .. gail_thre - 1)."""
    input: CriticInput = "state-action"
    """'state-action': D(s, a), WDAIL's; 'state-pair': D(s, s'), state-only as LWAIL."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "smoke": {"batch_size": 32, "steps": 2, "warmup_steps": 5, "warmup_rollouts": 1},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(("hidden", "lr", "batch_size", "steps", "warmup_steps"), POSITIVE),
        **dict.fromkeys(("gp_coef", "warmup_rollouts"), NON_NEGATIVE),
    }


@dataclass(frozen=True)
class WDAILConfig(RunConfig):
    """WDAIL (the release's `ppo_wdail_BL` defaults)."""

    ppo: PPOConfig = field(default_factory=lambda: SB3_PPO)
    """The release's PPO: 1 env, 2048 steps, 10 epochs, 32 minibatches (64 pairs), lr 3e-4,
    gamma 0.99, GAE 0.95, clip 0.2, entropy 0, vf 0.5, grad norm 0.5, 64-64 tanh: SB3's
    defaults. (Observations are normalized by `normalize_obs`, not by the policy.)"""
    linear_lr_decay: bool = True
    """PPO's learning rate falls linearly to 0 (the release's use_linear_lr_decay)."""
    normalize_obs: bool = True
    """VecNormalize observations (clip 10) for PPO and the critic (the release's ppo_obs_norm)."""
    freeze_obs_norm_after: int = 10
    """Rollouts after which the observation statistics stop updating (gail_thre: 10)."""
    critic: WDAILCriticConfig = field(default_factory=WDAILCriticConfig)
    reward_form: RewardForm = "exp"
    """The reward from D: 'exp' exp(D) (the release's reward_type 0), 'sigmoid', 'identity'
    (D itself) or 'softplus' (-log(1 - sigmoid(D)))."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {"smoke": {"freeze_obs_norm_after": 2}}
    FIELD_BOUNDS: ClassVar[FieldBounds] = {"freeze_obs_norm_after": NON_NEGATIVE}


@dataclass(frozen=True)
class WDAILICVFConfig(WDAILConfig, EncoderConfig):
    """WDAIL whose critic sees frozen ICVF embeddings phi(s) of raw states (Table 8); the
    generator as WDAIL's; the encoder as LWAIL's."""


def wdail_critic(
    feature_dim: int, action_dim: int, config: WDAILCriticConfig, reward_form: RewardForm
) -> Critic:
    """D as the release builds it: `config.hidden` tanh layers on (s, a) or (s, s') (what the
    critic sees of a state is `feature_dim` wide), pushed up on the expert, the learner's reward
    `reward_form` of D."""
    return Critic(
        feature_dim,
        config.hidden,
        INPUT_FORMS[config.input],
        action_dim=action_dim,
        activation=nn.Tanh,
        reward_transform=RewardTransform("high", reward_form),
        symbol="d",
    )


StateFeatures = Callable[[np.ndarray], Tensor]
"""(N, obs) raw states -> (N, k) what the critic sees of them (normalized states, or phi)."""


class DeferredRewardVecEnv(TransitionVecEnv):
    """Record every raw transition; the learner's reward is 0 until `CriticOnRollout` writes
    the critic's into the rollout buffer."""

    def learner_rewards(self, obs: Tensor, next_obs: Tensor, true: np.ndarray) -> np.ndarray:
        return np.zeros(len(true), dtype=np.float32)


class CriticOnRollout(BaseCallback):
    """At each rollout's end: the critic's steps on the rollout (recorded raw in `buffer`, whose
    capacity is one rollout) against the expert, then the rollout's rewards from the updated
    critic, then PPO's returns and advantages again; after `freeze_obs_norm_after` rollouts the
    generator's observation statistics stop updating."""

    def __init__(
        self,
        *,
        config: WDAILCriticConfig,
        reward_form: RewardForm,
        demos: Demonstrations,
        buffer: ReplayBuffer,
        features: StateFeatures,
        feature_dim: int,
        normalizer: VecNormalize | None,
        freeze_obs_norm_after: int,
        run: Run,
        device: torch.device | str,
        seed: int,
    ) -> None:
        super().__init__()
        self.config, self.demos = config, demos
        self.buffer, self.features, self.run = buffer, features, run
        self.normalizer, self.freeze_obs_norm_after = normalizer, freeze_obs_norm_after
        self.device = torch.device(device)
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        action_dim = buffer.actions.shape[1]
        self.critic = wdail_critic(feature_dim, action_dim, config, reward_form).to(self.device)
        self.optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.lr)
        self.rollouts = 0

    def state_dict(self) -> dict[str, Any]:
        """The critic, its Adam and generator, the rollout count (its schedule), and the
        generator's observation statistics that it reads and freezes (VecNormalize's running
        mean and variance as tensors, not VecNormalize's pickle, and whether they still
        update). Its buffer holds the last rollout only, which the next one overwrites."""
        state: dict[str, Any] = {
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "generator": self.generator.get_state(),
            "rollouts": self.rollouts,
        }
        if self.normalizer is not None:
            statistics = self.normalizer.obs_rms
            state["obs_statistics"] = {
                "mean": torch.from_numpy(statistics.mean.copy()),
                "var": torch.from_numpy(statistics.var.copy()),
                "count": float(statistics.count),
                "updating": self.normalizer.training,
            }
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.generator.set_state(state["generator"])
        self.rollouts = state["rollouts"]
        if self.normalizer is not None:
            saved = state["obs_statistics"]
            statistics = self.normalizer.obs_rms
            statistics.mean, statistics.var = saved["mean"].numpy(), saved["var"].numpy()
            statistics.count = saved["count"]
            self.normalizer.training = saved["updating"]

    def critic_input(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> Tensor:
        """(N, D) critic inputs of raw transitions."""
        second = (
            torch.as_tensor(actions, dtype=torch.float32, device=self.device)
            if self.critic.input_form == "state-action"
            else self.features(next_obs)
        )
        return self.critic.pair_input(self.features(obs), second)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        c, count = self.config, self.buffer.capacity
        assert self.buffer.size == count and self.buffer.position == 0, "one rollout per buffer"
        data = (self.buffer.obs, self.buffer.actions, self.buffer.next_obs)
        x_agent = self.critic_input(*(x.cpu().numpy() for x in data))
        x_expert = self.critic_input(
            self.demos.observations, self.demos.actions, self.demos.next_observations
        )
        rows: list[dict[str, float]] = []
        for _ in range(c.warmup_steps if self.rollouts < c.warmup_rollouts else c.steps):
            agent = draw_indices(count, c.batch_size, self.generator)
            expert = draw_indices(len(x_expert), c.batch_size, self.generator)
            loss, info = critic_loss(
                self.critic,
                x_expert[expert],
                x_agent[agent],
                c.gp_coef,
                self.generator,
                penalty="plain",  # as WDAIL's runs were made; the fast path rounds otherwise
            )
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            rows.append({key: value.item() for key, value in info.items()})
        with torch.no_grad():
            rewards = self.critic.reward_transform(self.critic(x_agent))
        self.rollouts += 1
        stats = {key: float(np.mean([row[key] for row in rows])) for key in rows[0]}
        stats |= {"critic/reward": rewards.mean().item(), "critic/updates": float(self.rollouts)}
        step = self.model.num_timesteps
        check_finite(stats, step, "critic update")
        self.run.log_train({"step": step, **stats})
        rollout = self.model.rollout_buffer
        rollout.rewards += rewards.cpu().numpy().reshape(rollout.rewards.shape)
        rollout.compute_returns_and_advantage(
            last_values=self.locals["values"], dones=self.locals["dones"]
        )
        if self.normalizer is not None and self.rollouts >= self.freeze_obs_norm_after:
            self.normalizer.training = False  # the release: envs.venv.eval()


def check_config(config: WDAILConfig) -> None:
    """Refuse settings that cannot run, before the run starts."""
    check_ppo(config.ppo, config.total_steps)
    for name in ("batch_size", "steps", "warmup_steps"):
        value = getattr(config.critic, name)
        if not isinstance(value, int) or value <= 0:
            raise UserError(f"critic.{name} must be a positive integer, got {value!r}")
    if config.critic.warmup_rollouts < 0 or config.freeze_obs_norm_after < 0:
        raise UserError("critic.warmup_rollouts and freeze_obs_norm_after must be >= 0")
    if config.critic.input not in INPUT_FORMS:
        raise UserError("critic.input must be 'state-action' or 'state-pair'")
    if config.reward_form not in REWARD_FORMS:
        raise UserError(f"reward_form must be one of {', '.join(REWARD_FORMS)}")


def run_wdail(config: WDAILConfig, run: Run, progress: bool, encoder: nn.Module | None) -> None:
    """WDAIL with the critic seeing `encoder`(raw s) (ICVF), or normalized states if None.
    Evaluations at rollout starts (`EvaluateOnRollouts`), each saving a checkpoint, and after
    the last rollout; a folder holding a checkpoint resumes at the rollout after it (module
    doc: what differs)."""
    task = get_task(config.task)
    check_config(config)
    demos = demonstrations_for(config, task)
    assert config.ppo.n_envs is not None and config.ppo.rollout_steps is not None
    buffer = ReplayBuffer(task.obs_dim, task.act_dim, config.ppo.rollout_steps, "cpu")
    venv: VecEnv = DeferredRewardVecEnv(
        make_venv(task, config.ppo.n_envs, config.seed), buffer, "cpu"
    )
    normalizer = None
    if config.normalize_obs:
        normalizer = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0)
        venv = normalizer
    critic = CriticOnRollout(
        config=config.critic,
        reward_form=config.reward_form,
        demos=demos,
        buffer=buffer,
        features=state_features(encoder, normalizer, config.device),
        feature_dim=task.obs_dim if encoder is None else encoder.dim,
        normalizer=normalizer,
        freeze_obs_norm_after=config.freeze_obs_norm_after,
        run=run,
        device=config.device,
        seed=config.seed + 1,
    )
    learner = make_ppo(config.ppo, venv, config.seed, config.device, config.linear_lr_decay)
    learner.set_logger(
        sb3_logger.Logger(None, [TrainLog(run, lambda: learner.num_timesteps, "PPO")])
    )
    state = resume_ppo_run(run, learner)
    if state is not None:
        critic.load_state_dict(state["critic"])
    bar = Progress(
        config.total_steps, f"{task.name} s{config.seed}", progress, done=learner.num_timesteps
    )
    evaluations = Evaluations(
        config, task, run, bar, obs_filter=normalizer.normalize_obs if normalizer else None
    )

    def checkpoint(step: int) -> None:
        save_ppo_checkpoint(run, step, learner, critic=critic.state_dict())

    learn_rollouts(
        learner,
        config.total_steps,
        config.ppo.rollout_steps,
        CallbackList(
            [
                critic,
                EvaluateOnRollouts(
                    evaluations,
                    config.eval_every,
                    checkpoint,
                    evaluated=None if state is None else state["step"],
                ),
            ]
        ),
    )
    evaluations.sb3(learner.num_timesteps, learner.policy)
    evaluations.finish()


def state_features(
    encoder: nn.Module | None, normalizer: VecNormalize | None, device: str
) -> StateFeatures:
    """What the critic sees of raw states: phi(s) with an encoder, else the states as the
    generator sees them (normalized by its current statistics, or raw)."""
    as_tensor = lambda x: torch.as_tensor(x, dtype=torch.float32, device=device)  # noqa: E731
    if encoder is not None:
        return lambda obs: embed(encoder, as_tensor(obs))
    if normalizer is not None:
        return lambda obs: as_tensor(normalizer.normalize_obs(obs))
    return as_tensor


def train_wdail(config: WDAILConfig, run: Run, progress: bool = True) -> None:
    run_wdail(config, run, progress, encoder=None)


def train_wdail_icvf(config: WDAILICVFConfig, run: Run, progress: bool = True) -> None:
    encoder = encoder_for(config, get_task(config.task))
    run_wdail(config, run, progress, encoder=encoder)


METHODS = (
    Method(
        "wdail",
        WDAILConfig,
        train_wdail,
        "WDAIL: Wasserstein critic on (s, a), exp(D) reward, PPO generator (B.4)",
    ),
    Method(
        "wdail-icvf",
        WDAILICVFConfig,
        train_wdail_icvf,
        "WDAIL whose critic sees frozen ICVF embeddings (Table 8)",
    ),
)
