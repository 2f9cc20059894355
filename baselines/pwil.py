"""PWIL (Dadashi et al. 2021, "Primal Wasserstein Imitation Learning"): a reward from a greedy
coupling of the agent's episode to the expert's atoms; as the LWAIL paper ran it (`pwil`), and
on the project's TD3 with state atoms (`pwil-td3-states`).

Reward (Dadashi et al. 2021, Algorithm 1): the expert data is N atoms of weight 1/N each
(state-action pairs, or states), standardized by the expert data's per-dimension std. Each
agent step is an atom of weight 1/T (T the task's episode length) moved greedily onto the
nearest expert atoms that still hold mass, at cost c = sum of (mass moved x Euclidean
distance); its reward is alpha * exp(-beta * T / sqrt(d) * c), alpha = beta = 5. The coupling
restarts with every episode.

`pwil`, the paper's setting. The LWAIL paper ran Kaixhin/imitation-learning's PWIL with its
defaults (B.4), one expert trajectory, no subsampling (B.2; `RunConfig`'s defaults):
- the learner is SAC (`baselines.sac`), one update per env step once `learning_starts`
  transitions are stored, after `start_steps` uniform random actions;
- atoms are state-action pairs (s_t, a_t);
- expert data is mixed into the replay (Kaixhin's mix_expert_data "mixed_batch"): every batch
  of `batch_size` rows holds `expert_fraction` of them from the expert's transitions, the rest
  from the agent's replay (`MixedReplay`).
The expert transitions are labelled alpha, PWIL's largest reward. That is what Kaixhin's code
gives them, and PWIL's own release too (google-research/pwil prefills its replay with the
demonstrations at reward_scale = alpha). It is also what PWIL's reward pays the expert's own
episode: replayed against its own atoms, each step sits on its own mass at zero cost
(tests/test_baselines2.py). Scoring them by a coupling would need an agent episode, which
expert transitions are not part of. They carry terminated = 0 (the demonstrations keep no
terminal flags; a demonstration ends at the time limit).

Why the project's own SAC rather than SB3's: Kaixhin's SAC is its own, so neither is the
paper's code; both are the standard one (twin Qs, learned temperature, target entropy -|A|).
What PWIL adds to it, the expert rows of every batch, is a few explicit lines here
(`MixedReplay.sample`, tested directly), where SB3 would need its ReplayBuffer's `sample`
overridden, an internal tied to its timeout and normalization handling. Here the run is the
project's off-policy loop (`lwail.training.loop`) with SAC as its learner (`SACLearner`) and
`MixedReplay` as its replay: its env stepping, warm-up, evaluation, train log, NaN checks,
`--device` and checkpoints (`lwail.checkpoint`) are TD3's, and it pays no SB3 per-step
overhead, which matters for a 200k-step run on one CPU core (quick scale).

`pwil-td3-states`: PWIL's reward on state atoms, on the project's TD3 loop with LWAIL's
warm-up and no expert transitions in the replay. It differs from LWAIL only in the reward
(both state-only, same TD3), the comparison that isolates the reward.

Why an env wrapper: the reward depends on the episode's history (which expert atoms earlier
steps used up), so it is not a function of (s, s') that a `RewardSource` could score at sample
time, and it must restart on `reset`, which only the env sees. PWIL's own release computes it
in its environment loop for the same reason. `PWILRewardWrapper` wraps the training env only; the
learner stores and samples its rewards like any env reward; the true reward stays in
`info["true_reward"]` for the training log, and evaluation runs on its own, unwrapped env, so
the curve reports true returns.

Uncertain (Kaixhin/imitation-learning's settings are recalled from its code, not re-read for
this module): the mixed batch's split (half expert, in a batch of 256 in all), the expert
label (alpha), SAC's settings (lr 3e-4 throughout, 256-256 ReLU, gamma 0.99, polyak 0.995,
initial temperature 1, 10k steps before updates; whether those first steps act at random),
and whether its coupling standardizes the atoms (PWIL's paper does, and so does this one).
Known departures from it: the actor's log std is squashed into [-5, 2] with orthogonal init
(IQ-Learn's networks; Kaixhin's, as SAC's paper, clamps it to [-20, 2]); no absorbing states
(Kaixhin has DAC's as an option): falls are terminal, time-limit ends bootstrap.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import gymnasium as gym
import numpy as np
import torch

from baselines.common import draw_indices
from baselines.sac import SAC, SACLearner
from lwail.bounds import (
    BUDGET,
    DISCOUNT,
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
    Bound,
    FieldBounds,
    ScaleBudgets,
)
from lwail.config import OffPolicyConfig, RunConfig, to_dict
from lwail.data.demonstrations import Demonstrations, demonstrations_for
from lwail.errors import UserError
from lwail.methods import Method
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.rewards import TRUE_REWARD, EnvReward
from lwail.rl.td3 import Batch
from lwail.runs import Run
from lwail.tasks import Task, get_task
from lwail.training.learner import max_action
from lwail.training.loop import Schedule, Stats, train_off_policy, train_single

MASS_TOLERANCE = 1e-12
"""Mass below this counts as zero (float residue of the 1/T and 1/N subtractions)."""

Atoms = Literal["state", "state-action"]


@dataclass(frozen=True)
class PWILRewardConfig:
    """PWIL's reward (Dadashi et al. 2021, Algorithm 1)."""

    alpha: float = 5.0
    """Reward scale (PWIL's paper; Kaixhin's imitation.reward_scale: 5)."""
    beta: float = 5.0
    """Reward bandwidth, multiplied by T / sqrt(d) (PWIL's paper; Kaixhin's
    reward_bandwidth_scale: 5)."""
    atoms: Atoms = "state-action"
    """What an atom is: the state-action pair (PWIL's paper, Kaixhin's state_only false) or the
    state."""

    FIELD_BOUNDS: ClassVar[FieldBounds] = dict.fromkeys(("alpha", "beta"), POSITIVE)


@dataclass(frozen=True)
class PWILConfig(RunConfig, PWILRewardConfig):
    """PWIL as the paper ran it: Kaixhin/imitation-learning's defaults (B.4), SAC learner."""

    expert_fraction: float = 0.5
    """Share of every batch drawn from the expert's transitions (Kaixhin's mixed_batch: half);
    0 trains on the agent's replay alone."""
    batch_size: int = 256
    """Rows per SAC update, expert and agent together (Kaixhin's training.batch_size)."""
    hidden: tuple[int, ...] = (256, 256)
    """Actor and Q hidden sizes (Kaixhin's model: 2 layers of 256)."""
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    temperature_lr: float = 3e-4
    """Adam learning rates (Kaixhin's training.learning_rate, one for all; SAC's paper)."""
    initial_temperature: float = 1.0
    """SAC's alpha at the start (log alpha = 0, as SAC's paper and SB3 start it)."""
    target_entropy: float | None = None
    """The temperature's target; None: -|A| (SAC's paper), resolved when the run starts."""
    gamma: float = 0.99
    tau: float = 0.005
    """Soft target update rate, every update (Kaixhin's polyak_factor 0.995)."""
    log_std_bounds: tuple[float, float] = (-5.0, 2.0)
    """The actor's log std range (IQ-Learn's actor, `baselines.iqlearn`)."""
    buffer_size: int = 1_000_000
    """Agent replay capacity (Kaixhin's memory.size)."""
    start_steps: int = 10_000
    """Uniform random actions for the first steps (SAC's usual warm-up; the project's TD3's)."""
    learning_starts: int = 10_000
    """SAC updates (one per env step) begin once this many transitions are stored (Kaixhin's
    training.start)."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "smoke": {"batch_size": 16, "start_steps": 500, "learning_starts": 500},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        "expert_fraction": Bound(0, 1, open_high=True),
        **dict.fromkeys(
            (
                "batch_size", "hidden", "actor_lr", "critic_lr", "temperature_lr",
                "initial_temperature", "learning_starts",
            ),
            POSITIVE,
        ),
        **dict.fromkeys(("target_entropy", "log_std_bounds"), FINITE),
        **dict.fromkeys(("gamma", "tau"), DISCOUNT),
        "buffer_size": BUDGET,
        "start_steps": NON_NEGATIVE,
    }  # fmt: skip


@dataclass(frozen=True)
class PWILTD3Config(OffPolicyConfig, PWILRewardConfig):
    """PWIL's reward on the project's TD3 loop (TD3 settings and warm-up as LWAIL's, Table 3)."""

    atoms: Atoms = "state"
    """State atoms: state-only, as LWAIL."""


class PWILRewarder:
    """The greedy coupling of one episode's agent atoms to the expert atoms.

    `expert_atoms` (N, d); `horizon` T, each agent step's mass being 1/T. `transported` is the
    mass moved so far this episode (1 after T steps).
    """

    def __init__(
        self, expert_atoms: np.ndarray, horizon: int, alpha: float = 5.0, beta: float = 5.0
    ) -> None:
        atoms = np.asarray(expert_atoms, dtype=np.float64)
        if atoms.ndim != 2 or len(atoms) == 0:
            raise ValueError(f"expert atoms must be a non-empty (N, d) array, got {atoms.shape}")
        self.mean = atoms.mean(axis=0)
        std = atoms.std(axis=0)
        self.scale = np.where(std < 10 * np.finfo(np.float64).eps, 1.0, std)  # as sklearn's
        self.atoms = (atoms - self.mean) / self.scale
        self.horizon, self.alpha = horizon, alpha
        self.bandwidth = beta * horizon / math.sqrt(atoms.shape[1])
        self.reset()

    def reset(self) -> None:
        """A new episode: every expert atom holds 1/N again."""
        self.weights = np.full(len(self.atoms), 1.0 / len(self.atoms))
        self.transported = 0.0

    def cost(self, atom: np.ndarray) -> float:
        """Move this agent atom's 1/T onto the nearest expert atoms with mass left; the cost."""
        x = (np.asarray(atom, dtype=np.float64) - self.mean) / self.scale
        distances = np.linalg.norm(self.atoms - x, axis=1)
        distances[self.weights <= 0.0] = np.inf
        weight, cost = 1.0 / self.horizon, 0.0
        while weight > MASS_TOLERANCE:
            i = int(np.argmin(distances))
            if not np.isfinite(distances[i]):
                break  # no expert mass left (only past T steps)
            moved = min(weight, self.weights[i])
            cost += moved * distances[i]
            weight -= moved
            self.transported += moved
            self.weights[i] -= moved
            if self.weights[i] <= MASS_TOLERANCE:
                self.weights[i] = 0.0
                distances[i] = np.inf
        return cost

    def reward(self, atom: np.ndarray) -> float:
        """alpha * exp(-beta * T / sqrt(d) * cost): alpha when the step sits on expert mass."""
        return self.alpha * math.exp(-self.bandwidth * self.cost(atom))


class PWILRewardWrapper(gym.Wrapper):
    """The env with PWIL's reward of (s_t[, a_t]), the state the action is taken in (as the
    release computes it); the true reward in `info[TRUE_REWARD]`; the coupling reset with the
    env."""

    def __init__(self, env: gym.Env, rewarder: PWILRewarder, use_actions: bool) -> None:
        super().__init__(env)
        self.rewarder, self.use_actions = rewarder, use_actions
        self.obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.rewarder.reset()
        self.obs, info = self.env.reset(**kwargs)
        return self.obs, info

    def state_dict(self) -> dict[str, Any]:
        """The episode's coupling so far and the state the next action is taken in (for
        checkpoints, `lwail.checkpoint.env_state`)."""
        assert self.obs is not None, "reset the env first"
        return {
            "weights": torch.from_numpy(self.rewarder.weights.copy()),
            "transported": self.rewarder.transported,
            "obs": torch.from_numpy(np.array(self.obs)),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rewarder.weights = state["weights"].numpy().copy()
        self.rewarder.transported = state["transported"]
        self.obs = state["obs"].numpy().copy()

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        assert self.obs is not None, "reset the env first"
        atom = np.concatenate([self.obs, action]) if self.use_actions else self.obs
        reward = self.rewarder.reward(atom)
        self.obs, true_reward, terminated, truncated, info = self.env.step(action)
        return self.obs, reward, terminated, truncated, {**info, TRUE_REWARD: float(true_reward)}


class MixedReplay:
    """The agent's replay with the expert's transitions mixed into every batch: of `batch_size`
    rows, round(expert_fraction x batch_size) are expert transitions (reward `expert_reward`,
    not terminal; drawn without replacement, tiled when the expert set is smaller), after the
    agent's, which are drawn uniformly from `buffer`."""

    def __init__(
        self,
        buffer: ReplayBuffer,
        demos: Demonstrations,
        *,
        expert_reward: float,
        expert_fraction: float,
    ) -> None:
        self.buffer = buffer
        self.expert_reward, self.expert_fraction = expert_reward, expert_fraction
        self.expert_obs, self.expert_actions, self.expert_next_obs = (
            torch.as_tensor(x, dtype=torch.float32, device=buffer.device)
            for x in (demos.observations, demos.actions, demos.next_observations)
        )

    def expert_rows(self, batch_size: int) -> int:
        return round(self.expert_fraction * batch_size)

    def draw(
        self, batch_size: int, generators: Sequence[torch.Generator]
    ) -> tuple[Batch, list[Stats]]:
        """The loop's `Replay`: one seed's mixed batch, and the mean reward of its agent rows
        (PWIL's rewards, what the coupling pays the agent)."""
        batch = self.sample(batch_size, generators[0])
        agent_rows = batch_size - self.expert_rows(batch_size)
        return batch, [{"train/reward": batch.rewards[:agent_rows].mean()}]

    def sample(self, batch_size: int, generator: torch.Generator) -> Batch:
        """(batch_size, ...): the agent's rows first, then the expert's."""
        count = self.expert_rows(batch_size)
        agent = self.buffer.sample(batch_size - count, generator)
        i = draw_indices(len(self.expert_obs), count, generator)
        device = self.buffer.device
        return Batch(
            obs=torch.cat([agent.obs, self.expert_obs[i]]),
            actions=torch.cat([agent.actions, self.expert_actions[i]]),
            rewards=torch.cat(
                [agent.rewards, torch.full((count,), self.expert_reward, device=device)]
            ),
            next_obs=torch.cat([agent.next_obs, self.expert_next_obs[i]]),
            terminated=torch.cat([agent.terminated, torch.zeros(count, device=device)]),
        )


def check_atoms(config: PWILRewardConfig) -> None:
    """What `lwail.config.validate`'s numeric bounds cannot say: the atoms' kind."""
    if config.atoms not in ("state", "state-action"):
        raise UserError(f"atoms must be 'state' or 'state-action', not {config.atoms!r}")


def make_rewarder(demos: Demonstrations, task: Task, config: PWILRewardConfig) -> PWILRewarder:
    """The coupling to the demonstrations' states, or state-action pairs."""
    expert = demos.observations
    if config.atoms == "state-action":
        expert = np.concatenate([demos.observations, demos.actions], axis=1)
    return PWILRewarder(expert, task.max_episode_steps, config.alpha, config.beta)


def check_config(config: PWILConfig) -> None:
    """Beyond the numeric bounds (`lwail.config.validate`): the atoms, and agent rows left in
    every batch."""
    check_atoms(config)
    if round(config.expert_fraction * config.batch_size) >= config.batch_size:
        raise UserError(
            f"expert_fraction {config.expert_fraction} leaves no agent rows in a batch of "
            f"{config.batch_size}"
        )


def pwil_schedule(config: PWILConfig) -> Schedule:
    """The SAC loop's warm-up, update start, buffer and batch (Kaixhin's)."""
    return Schedule(
        start_steps=config.start_steps,
        learning_starts=config.learning_starts,
        buffer_size=config.buffer_size,
        batch_size=config.batch_size,
    )


def train_pwil(config: PWILConfig, run: Run, progress: bool = True) -> None:
    """PWIL on the off-policy loop: SAC on the env's PWIL rewards (`PWILRewardWrapper`), each
    update on a batch with expert rows (`MixedReplay`)."""
    task = get_task(config.task)
    if config.target_entropy is None:
        config = dataclasses.replace(config, target_entropy=-float(task.act_dim))
    check_config(config)
    run.record_config(to_dict(config))
    demos = demonstrations_for(config, task)
    device = torch.device(config.device)
    rewarder = make_rewarder(demos, task, config)
    use_actions = config.atoms == "state-action"
    assert config.target_entropy is not None
    agent = SAC(
        obs_dim=task.obs_dim,
        act_dim=task.act_dim,
        max_action=max_action(task),
        hidden=config.hidden,
        actor_lr=config.actor_lr,
        critic_lr=config.critic_lr,
        temperature_lr=config.temperature_lr,
        initial_temperature=config.initial_temperature,
        target_entropy=config.target_entropy,
        gamma=config.gamma,
        tau=config.tau,
        log_std_bounds=config.log_std_bounds,
        device=device,
        generator=torch.Generator(device=device).manual_seed(config.seed),
    )
    train_single(
        config,
        pwil_schedule(config),
        SACLearner(agent),
        lambda buffers, _: MixedReplay(
            buffers.buffers[0],
            demos,
            expert_reward=config.alpha,
            expert_fraction=config.expert_fraction,
        ),
        EnvReward(),
        run,
        checkpoints=agent,
        progress=progress,
        env_wrapper=lambda env: PWILRewardWrapper(env, rewarder, use_actions),
    )


def train_pwil_td3_states(config: PWILTD3Config, run: Run, progress: bool = True) -> None:
    task = get_task(config.task)
    check_atoms(config)
    rewarder = make_rewarder(demonstrations_for(config, task), task, config)
    use_actions = config.atoms == "state-action"
    train_off_policy(
        config,
        EnvReward(),
        run,
        progress,
        env_wrapper=lambda env: PWILRewardWrapper(env, rewarder, use_actions),
    )


METHODS = (
    Method(
        "pwil",
        PWILConfig,
        train_pwil,
        "PWIL as the paper ran it (Kaixhin's defaults, B.4): SAC, state-action atoms, expert "
        "transitions in every batch",
    ),
    Method(
        "pwil-td3-states",
        PWILTD3Config,
        train_pwil_td3_states,
        "PWIL's reward on state atoms, LWAIL's TD3, no expert replay (LWAIL but for the reward)",
    ),
)
