"""What the baselines share: the train log fed from SB3/imitation loggers, SB3's PPO as a
generator (config, venv, eval callback), a VecEnv wrapper that records every transition and may
replace the reward, and expert index draws.

Every method evaluates through `lwail.training.evaluation.Evaluations` (first reset seeded
seed + 100, deterministic actions), so all curves have the same columns and meaning.
"""

from __future__ import annotations

import numbers
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Literal

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import KVWriter
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper
from torch import Tensor, nn

from lwail.bounds import DISCOUNT, NON_NEGATIVE, POSITIVE, PROBABILITY, FieldBounds, ScaleBudgets
from lwail.checkpoint import load_checkpoint, save_checkpoint
from lwail.errors import UserError
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.rewards import TRUE_REWARD
from lwail.runs import Run, check_finite
from lwail.tasks import Task
from lwail.training.evaluation import Evaluations

Activation = Literal["tanh", "relu"]
ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


class TrainLog(KVWriter):
    """An SB3/imitation logger output: each dump's numbers become a train.csv row at the step
    `step()` gives (keys as the library names them, imitation's 'mean/' prefix dropped), after
    checking that every loss in it is finite."""

    def __init__(self, run: Run, step: Callable[[], int], where: str) -> None:
        self.run, self.step, self.where = run, step, where

    def write(self, key_values: dict[str, Any], key_excluded: Any, step: int = 0) -> None:
        row = {
            key.removeprefix("mean/"): float(value)
            for key, value in key_values.items()
            if isinstance(value, numbers.Real) and not isinstance(value, bool)
        }
        if not row:
            return
        at = self.step()
        check_finite({k: v for k, v in row.items() if "loss" in k}, at, self.where)
        self.run.log_train({"step": at, **row})

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class PPOConfig:
    """SB3's PPO as a generator. A None field takes the method's source value when the run
    starts (imitation's tuned file for GAIL/AIRL); the resolved values are saved with the run."""

    n_envs: int | None = None
    """Envs in the (in-process) VecEnv; imitation's benchmarks: 8 (its environment ingredient's
    num_vec)."""
    rollout_steps: int | None = None
    """Env steps per rollout over all envs (imitation's `rl.batch_size`); n_steps per env is
    rollout_steps // n_envs. One generator round of GAIL/AIRL is one rollout."""
    batch_size: int | None = None
    """PPO minibatch size."""
    n_epochs: int | None = None
    learning_rate: float | None = None
    gamma: float | None = None
    gae_lambda: float | None = None
    clip_range: float | None = None
    ent_coef: float | None = None
    vf_coef: float | None = None
    max_grad_norm: float | None = None
    net_arch: tuple[int, ...] | None = None
    """Hidden sizes of the policy and of the value net (separate nets)."""
    activation: Activation | None = None
    normalize_obs: bool | None = None
    """Normalize observations with imitation's NormalizeFeaturesExtractor(RunningNorm)."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "smoke": {"n_envs": 2, "rollout_steps": 250, "batch_size": 50, "n_epochs": 2},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(
            (
                "n_envs", "rollout_steps", "batch_size", "n_epochs", "learning_rate",
                "clip_range", "max_grad_norm", "net_arch",
            ),
            POSITIVE,
        ),
        "gamma": DISCOUNT,
        "gae_lambda": PROBABILITY,
        **dict.fromkeys(("ent_coef", "vf_coef"), NON_NEGATIVE),
    }  # fmt: skip

    @property
    def n_steps(self) -> int:
        assert self.rollout_steps is not None and self.n_envs is not None
        return self.rollout_steps // self.n_envs


SB3_PPO = PPOConfig(
    n_envs=1,
    rollout_steps=2048,
    batch_size=64,
    n_epochs=10,
    learning_rate=3e-4,
    gamma=0.99,
    gae_lambda=0.95,
    clip_range=0.2,
    ent_coef=0.0,
    vf_coef=0.5,
    max_grad_norm=0.5,
    net_arch=(64, 64),
    activation="tanh",
    normalize_obs=False,
)
"""SB3 2.9's PPO defaults ('MlpPolicy': 64-64 tanh), on one env and raw observations."""


def check_ppo(ppo: PPOConfig, total_steps: int) -> None:
    """Refuse an unresolved or unrunnable PPO config, before the run starts."""
    missing = [f.name for f in fields(ppo) if getattr(ppo, f.name) is None]
    if missing:
        raise UserError(f"ppo fields without a value: {', '.join(missing)}")
    assert ppo.rollout_steps is not None and ppo.n_envs is not None
    if ppo.n_envs <= 0 or ppo.rollout_steps % ppo.n_envs != 0:
        raise UserError(f"ppo.n_envs={ppo.n_envs} must divide ppo.rollout_steps evenly")
    if ppo.rollout_steps > total_steps:
        raise UserError(
            f"total_steps={total_steps} is less than one PPO rollout ({ppo.rollout_steps} steps)"
        )


def policy_kwargs(
    net_arch: tuple[int, ...], activation: Activation, normalize_obs: bool
) -> dict[str, Any]:
    """ActorCriticPolicy keywords; (32, 32) tanh is imitation's FeedForward32Policy."""
    kwargs: dict[str, Any] = {
        "net_arch": {"pi": list(net_arch), "vf": list(net_arch)},
        "activation_fn": ACTIVATIONS[activation],
    }
    if normalize_obs:
        # only imitation's tuned GAIL/AIRL/BC set it; imitation is optional (imitation_optional)
        from imitation.policies.base import NormalizeFeaturesExtractor
        from imitation.util import networks

        kwargs["features_extractor_class"] = NormalizeFeaturesExtractor
        kwargs["features_extractor_kwargs"] = {"normalize_class": networks.RunningNorm}
    return kwargs


def make_venv(
    task: Task, n_envs: int, seed: int, outer: Callable[[gym.Env], gym.Env] | None = None
) -> DummyVecEnv:
    """`n_envs` copies of the task in one process, each in SB3's Monitor, then in `outer` if
    given (imitation's trainers pass its RolloutInfoWrapper, as its `make_vec_env` does); env
    i's first reset is seeded seed + i."""

    def make() -> gym.Env:
        env = Monitor(task.make_env())
        return outer(env) if outer is not None else env

    venv = DummyVecEnv([make] * n_envs)
    venv.seed(seed)
    return venv


def make_ppo(
    ppo: PPOConfig, venv: VecEnv, seed: int, device: str, linear_lr_decay: bool = False
) -> PPO:
    """SB3's PPO with `ppo`'s settings; `linear_lr_decay`: the learning rate falls linearly to
    0 over the run (lr * remaining fraction at each update, as pytorch-a2c-ppo-acktr decays it)."""
    assert ppo.net_arch is not None and ppo.activation is not None
    assert ppo.learning_rate is not None
    lr = LinearSchedule(ppo.learning_rate, 0.0, 1.0) if linear_lr_decay else ppo.learning_rate
    return PPO(
        "MlpPolicy",
        venv,
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        learning_rate=lr,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        clip_range=ppo.clip_range,
        ent_coef=ppo.ent_coef,
        vf_coef=ppo.vf_coef,
        max_grad_norm=ppo.max_grad_norm,
        policy_kwargs=policy_kwargs(ppo.net_arch, ppo.activation, bool(ppo.normalize_obs)),
        seed=seed,
        device=device,
        verbose=0,
    )


class EvaluateOnRollouts(BaseCallback):
    """Evaluate the PPO policy at the start of the first rollout at or after each multiple of
    `every` env steps. There `model.num_timesteps` steps have been collected and learned from,
    and that true count is the curve row's step. The evaluation after the last update is the
    caller's (no rollout starts after it). `checkpoint(step)` runs after each evaluation;
    `evaluated`: the step of a resumed run's last evaluation, which is not repeated."""

    def __init__(
        self,
        evaluations: Evaluations,
        every: int,
        checkpoint: Callable[[int], None] | None = None,
        evaluated: int | None = None,
    ) -> None:
        super().__init__()
        self.evaluations, self.every, self.checkpoint = evaluations, every, checkpoint
        self.next_step = 0 if evaluated is None else self.after(evaluated)

    def after(self, step: int) -> int:
        """The first multiple of `every` after `step`."""
        return (step // self.every + 1) * self.every

    def _on_rollout_start(self) -> None:
        step = self.model.num_timesteps
        # SB3 dumps an update's losses after the next rollout: check them before its policy acts
        recorded = self.model.logger.name_to_value
        check_finite({k: v for k, v in recorded.items() if "loss" in k}, step, "PPO update")
        self.evaluations.progress.advance_to(step)
        if step >= self.next_step:
            self.evaluations.sb3(step, self.model.policy)
            self.next_step = self.after(step)
            if self.checkpoint is not None:
                self.checkpoint(step)

    def _on_step(self) -> bool:
        return True


def ppo_state(learner: PPO) -> dict[str, Any]:
    """What a checkpoint keeps of SB3's PPO between two rollouts: its policy (a
    NormalizeFeaturesExtractor's RunningNorm buffers included) and optimizer, its step and
    update counts, the recent episodes behind its `rollout/ep_*_mean` logs, and numpy's global
    RNG, from which SB3 shuffles minibatches (and imitation samples its replay buffer).

    Not kept: the VecEnv, its episodes in progress and SB3's last observation. A resumed
    learner's first `learn` resets every env, as at the run's start (env i's reset seeded
    seed + i), so the episodes in progress at the checkpoint are cut (their partial returns
    never logged) and later numbers differ from an uninterrupted run's."""
    name, key, pos, has_gauss, gauss = np.random.get_state()
    assert name == "MT19937"
    return {
        "policy": learner.policy.state_dict(),
        "optimizer": learner.policy.optimizer.state_dict(),
        "num_timesteps": learner.num_timesteps,
        "n_updates": learner._n_updates,
        "episodes": [
            {k: float(v) for k, v in episode.items()} for episode in learner.ep_info_buffer or ()
        ],
        "numpy_rng": {
            "key": torch.from_numpy(key.astype(np.int64)),
            "pos": pos,
            "has_gauss": has_gauss,
            "gauss": gauss,
        },
    }


def restore_ppo(learner: PPO, state: dict[str, Any]) -> None:
    """Put `ppo_state`'s state into a fresh learner of the same config; its next `learn` (with
    reset_num_timesteps=False) goes on from the saved step."""
    learner.policy.load_state_dict(state["policy"])
    learner.policy.optimizer.load_state_dict(state["optimizer"])
    learner.num_timesteps, learner._n_updates = state["num_timesteps"], state["n_updates"]
    learner.ep_info_buffer = deque(state["episodes"], maxlen=learner._stats_window_size)
    learner.ep_success_buffer = deque(maxlen=learner._stats_window_size)  # no task reports any
    rng = state["numpy_rng"]
    key = rng["key"].numpy().astype(np.uint32)
    np.random.set_state(("MT19937", key, rng["pos"], rng["has_gauss"], rng["gauss"]))


def pending_logs(learner: PPO) -> dict[str, float]:
    """The numbers SB3's logger holds for its next dump, as `TrainLog` writes them. Between two
    rollouts of one `learn` they are the last update's losses, which SB3 dumps with the next
    rollout's episode stats: a checkpoint there keeps them, so that its row is whole."""
    return {
        key: float(value)
        for key, value in learner.logger.name_to_value.items()
        if isinstance(value, numbers.Real) and not isinstance(value, bool)
    }


def restore_pending_logs(learner: PPO, logs: dict[str, float]) -> None:
    for key, value in logs.items():
        learner.logger.record(key, value)


def resume_ppo_run(run: Run, learner: PPO) -> dict[str, Any] | None:
    """Begin `run`; where its folder holds a checkpoint (`save_ppo_checkpoint`'s), put the
    learner and its unlogged losses back as they were and return the checkpoint, whose
    method-specific parts the caller restores; else None."""
    if not run.begin(resumable=True):
        return None
    state = load_checkpoint(run, None)
    restore_ppo(learner, state["ppo"])
    restore_pending_logs(learner, state["pending_logs"])
    return state


def save_ppo_checkpoint(run: Run, step: int, learner: PPO, **parts: Any) -> None:
    """The checkpoint after the evaluation at `step`: the learner, its losses SB3 has not
    logged yet, and the method's own `parts`."""
    state = {"ppo": ppo_state(learner), "pending_logs": pending_logs(learner), **parts}
    save_checkpoint(run, step, None, state)


def learn_rollouts(
    learner: PPO, total_steps: int, rollout_steps: int, callback: BaseCallback
) -> None:
    """One SB3 `learn` over the run's whole rollouts, floor(total_steps / rollout_steps) of
    them, going on from the learner's step count (a resumed run's): with
    reset_num_timesteps=False SB3 keeps its counters and measures its progress, hence the
    learning-rate schedule, from the run's start; a fresh learner starts as with True. Then the
    last update's losses are dumped (SB3 would with the next rollout)."""
    budget = total_steps // rollout_steps * rollout_steps
    learner.learn(
        total_timesteps=budget - learner.num_timesteps,
        callback=callback,
        reset_num_timesteps=False,
    )
    learner.logger.dump(learner.num_timesteps)


class TransitionVecEnv(VecEnvWrapper):
    """Store every env transition in `buffer` (the true s' of an episode's last step, from the
    info; time-limit ends are not terminal; the env's reward in `rewards`), keep the env's
    reward in `info[TRUE_REWARD]`, and return `learner_rewards` in its place. Subclasses choose
    the learner's reward and may act after each stored transition (`stored`)."""

    def __init__(self, venv: VecEnv, buffer: ReplayBuffer, device: torch.device | str) -> None:
        super().__init__(venv)
        self.buffer = buffer
        self.device = torch.device(device)
        self.steps = 0
        self.obs: np.ndarray | None = None
        self.actions: np.ndarray | None = None

    def learner_rewards(self, obs: Tensor, next_obs: Tensor, true: np.ndarray) -> np.ndarray:
        """(n_envs,) rewards the learner sees for these (n_envs, obs) transitions."""
        raise NotImplementedError

    def stored(self, step: int) -> None:
        """The `step`-th transition (counted over all envs) was just stored."""

    def reset(self) -> Any:
        self.obs = self.venv.reset()
        return self.obs

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, true_rewards, dones, infos = self.venv.step_wait()
        assert self.obs is not None and self.actions is not None
        next_obs = np.array(obs, copy=True)
        for i, done in enumerate(dones):
            if done:  # the VecEnv already reset this env; s' is in the info
                next_obs[i] = infos[i]["terminal_observation"]
        as_tensor = lambda x: torch.as_tensor(x, dtype=torch.float32, device=self.device)  # noqa: E731
        rewards = self.learner_rewards(as_tensor(self.obs), as_tensor(next_obs), true_rewards)
        for i, info in enumerate(infos):
            info[TRUE_REWARD] = float(true_rewards[i])
            terminated = bool(dones[i]) and not info.get("TimeLimit.truncated", False)
            self.buffer.add(self.obs[i], self.actions[i], true_rewards[i], next_obs[i], terminated)
            self.steps += 1
            self.stored(self.steps)
        self.obs = obs
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos


def draw_indices(n: int, count: int, generator: torch.Generator) -> Tensor:
    """`count` indices into `n` items, on the generator's device: a random subset if n >= count,
    else the items tiled to at least `count` and drawn from without replacement (each appears
    about equally often)."""
    device = generator.device
    tiled = torch.arange(n, device=device).repeat(-(-count // n))
    return tiled[torch.randperm(len(tiled), generator=generator, device=device)[:count]]
