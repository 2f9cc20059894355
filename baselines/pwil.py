"""PWIL (Dadashi et al. 2021, "Primal Wasserstein Imitation Learning"): a reward from a greedy
coupling of the agent's episode to the expert's atoms, with the project's TD3 as the learner.

Reward (Dadashi et al. 2021, Algorithm 1): the expert data is N atoms of weight 1/N each
(states by default, since LWAIL and its comparisons are state-only; state-action pairs as an
option), standardized by the expert data's per-dimension std. Each agent step is an atom of
weight 1/T (T the task's episode length) moved greedily onto the nearest expert atoms that
still hold mass, at cost c = sum of (mass moved x Euclidean distance); its reward is
alpha * exp(-beta * T / sqrt(d) * c), alpha = beta = 5. The coupling restarts with every episode.

Why an env wrapper: the reward depends on the episode's history (which expert atoms earlier
steps used up), so it is not a function of (s, s') that a `RewardSource` could score at sample
time, and it must restart on `reset`, which only the env sees. The release computes it in its
environment loop for the same reason. `PWILRewardWrapper` wraps the training env only; TD3
stores and samples its rewards like any env reward; the true reward stays in
`info["true_reward"]` for the training log, and evaluation runs on its own, unwrapped env, so
the curve reports true returns. The trainer only gained `env_wrapper=` (`lwail.trainer`).

Why TD3 rather than SB3's SAC: PWIL's paper learns with D4PG and the release the paper used
(Kaixhin/imitation-learning, B.4) with SAC; neither is on this stack. The LWAIL paper's own
off-policy learner is TD3 (Table 3), and running PWIL on the same loop, the same TD3 and the
same warm-up as LWAIL makes the comparison one of rewards alone (and the project's TD3 is the
fast, tested one). Not done: PWIL's own release prefills the replay buffer with expert
transitions, and Kaixhin's mixes expert transitions into every batch (mix_expert_data); here
the learner sees only its own transitions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from lwail.config import OffPolicyConfig
from lwail.data.demos import demonstrations_for
from lwail.errors import UserError
from lwail.methods import Method, register
from lwail.rewards import EnvReward
from lwail.runs import Run
from lwail.tasks import get_task
from lwail.trainer import TRUE_REWARD, train_off_policy

MASS_TOLERANCE = 1e-12
"""Mass below this counts as zero (float residue of the 1/T and 1/N subtractions)."""


@dataclass(frozen=True)
class PWILConfig(OffPolicyConfig):
    """PWIL on the project's TD3 loop (TD3 settings and warm-up as LWAIL's, Table 3)."""

    alpha: float = 5.0
    """Reward scale (PWIL's paper, Kaixhin's reward_scale: 5)."""
    beta: float = 5.0
    """Reward bandwidth, multiplied by T / sqrt(d) (PWIL's paper, reward_bandwidth_scale: 5)."""
    atoms: Literal["state", "state-action"] = "state"
    """What an atom is: the state (state-only, as LWAIL) or the state-action pair (PWIL's
    paper default)."""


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

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        assert self.obs is not None, "reset the env first"
        atom = np.concatenate([self.obs, action]) if self.use_actions else self.obs
        reward = self.rewarder.reward(atom)
        self.obs, true_reward, terminated, truncated, info = self.env.step(action)
        return self.obs, reward, terminated, truncated, {**info, TRUE_REWARD: float(true_reward)}


def train_pwil(config: PWILConfig, run: Run, progress: bool = True) -> None:
    task = get_task(config.task)
    if config.alpha <= 0 or config.beta <= 0:
        raise UserError(f"alpha and beta must be positive, got {config.alpha}, {config.beta}")
    if config.atoms not in ("state", "state-action"):
        raise UserError(f"atoms must be 'state' or 'state-action', not {config.atoms!r}")
    demos = demonstrations_for(config, task)
    use_actions = config.atoms == "state-action"
    atoms = (
        np.concatenate([demos.observations, demos.actions], axis=1)
        if use_actions
        else demos.observations
    )
    rewarder = PWILRewarder(atoms, task.max_episode_steps, config.alpha, config.beta)
    train_off_policy(
        config,
        EnvReward(),
        run,
        progress,
        env_wrapper=lambda env: PWILRewardWrapper(env, rewarder, use_actions),
    )


register(
    Method(
        "pwil",
        PWILConfig,
        train_pwil,
        "PWIL: greedy-coupling Wasserstein reward (state atoms), on the project's TD3",
    )
)
