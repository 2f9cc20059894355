"""Does an encoder phi embed the task's dynamics, or is it still, in effect, its random init?

An ICVF trained too briefly (20k steps) stays close to the random network it started from, and
LWAIL on it fails where it learns with a trained one (docs/decisions/icvf-budget.md). These
numbers tell the two apart, on states of the task's random dataset:

- `cka_to_init`: linear CKA between phi(s) and an untrained phi's (same shape, seed 0) on the
  same states: 1 is the init's geometry, a trained encoder has moved far from it.
- `step_ratio`: the mean distance of one env step, ||phi(s') - phi(s)||, over the mean distance
  of two random states; `raw_step_ratio` is the same for raw states. An embedding of dynamics
  puts one step close against the spread of the data.
- `velocity_share`: the share of phi's sensitivity (||d phi / d s_k|| times s_k's spread) due
  to the velocities, which a random init inherits from their large spread.
- `effective_rank`: exp of the entropy of phi(s)'s normalized singular values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from lwail.data.demonstrations import Transitions
from lwail.rl.critic import Critic, CriticConfig, critic_loss
from lwail.rl.icvf import ICVF, ICVFConfig, Phi
from lwail.tasks import Task

PROBE_STATES = 2048
"""Random-dataset transitions the numbers are measured on (fixed: drawn by seed 0)."""


@dataclass(frozen=True)
class ProbeStates:
    """Transitions (s, s') of the random dataset, and which observation dims are velocities."""

    obs: Tensor
    next_obs: Tensor
    velocity_dims: slice

    @classmethod
    def sample(
        cls, observations: np.ndarray, next_observations: np.ndarray, velocities: int
    ) -> ProbeStates:
        """PROBE_STATES transitions drawn with their own generator (a training run's random
        state is untouched); the last `velocities` dims of an observation are velocities."""
        index = np.random.default_rng(0).choice(
            len(observations), min(PROBE_STATES, len(observations)), replace=False
        )
        as_tensor = lambda a: torch.as_tensor(a[np.sort(index)], dtype=torch.float32)  # noqa: E731
        dims = observations.shape[1]
        return cls(
            as_tensor(observations), as_tensor(next_observations), slice(dims - velocities, dims)
        )


def untrained_phi(obs_dim: int, hidden: tuple[int, ...], seed: int = 0) -> Phi:
    """The phi an ICVF of this shape and seed starts from (member 0 of `ICVF`, before any step)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return ICVF(obs_dim, ICVFConfig(hidden=hidden)).phi.requires_grad_(False)


def linear_cka(x: Tensor, y: Tensor) -> float:
    """Linear centered kernel alignment of two (N, d) representations of the same N inputs."""
    x, y = x - x.mean(0), y - y.mean(0)
    x, y = x.double(), y.double()
    cross = (x.T @ y).square().sum()
    return float(cross / ((x.T @ x).square().sum().sqrt() * (y.T @ y).square().sum().sqrt()))


def step_ratio(states: Tensor, next_states: Tensor) -> float:
    """Mean one-step distance over the mean distance of states paired with a shifted copy."""
    step = (next_states - states).norm(dim=-1).mean()
    spread = (states - states.roll(1, dims=0)).norm(dim=-1).mean()
    return float(step / spread)


def effective_rank(x: Tensor) -> float:
    singular = torch.linalg.svdvals((x - x.mean(0)).double())
    p = singular / singular.sum()
    return float(torch.exp(-(p * torch.log(p.clamp_min(1e-30))).sum()))


def velocity_share(phi: Phi, probe: ProbeStates) -> float:
    """Share of sum_k E||d phi / d s_k|| * std(s_k) that falls on the velocity dims."""
    states = probe.obs[:256]
    jacobian = torch.func.vmap(torch.func.jacrev(phi))(states)  # (N, d_out, obs)
    sensitivity = jacobian.detach().norm(dim=1).mean(0) * probe.obs.std(0)
    return float(sensitivity[probe.velocity_dims].sum() / sensitivity.sum())


def embedding_numbers(phi: Phi, probe: ProbeStates) -> dict[str, float]:
    """The numbers above for `phi`, measured on `probe`."""
    phi = phi.cpu().eval()
    with torch.no_grad():
        embedded, embedded_next = phi(probe.obs), phi(probe.next_obs)
        init = untrained_phi(phi.obs_dim, (phi.net[0].out_features, phi.dim))(probe.obs)
    return {
        "cka_to_init": linear_cka(embedded, init),
        "step_ratio": step_ratio(embedded, embedded_next),
        "raw_step_ratio": step_ratio(probe.obs, probe.next_obs),
        "velocity_share": velocity_share(phi, probe),
        "effective_rank": effective_rank(embedded),
    }


def velocity_count(task: Task) -> int:
    """How many of the task's observation dims are velocities: its MuJoCo model's nv (gymnasium's
    MuJoCo and maze observations end with qvel)."""
    env = task.make_env()
    try:
        return int(env.unwrapped.model.nv)
    finally:
        env.close()


PROBE_PAIRS = 1000
"""Pairs a side in the reward probe (LWAIL's critic batch is 4000: a quarter keeps the check to a
minute; the authors' encoders and the 20k ones stay far apart at it,
lwail/bundled/encoders/README.md)."""


def saturated_pairs(task: Task, count: int = PROBE_PAIRS, seed: int = 0) -> tuple[Tensor, Tensor]:
    """(s, s') of random saturated actions (each component -1 or +1 of its range): the thrashing
    LWAIL on an untrained embedding settles into (docs/decisions/encoder-check.md)."""
    env = task.make_env()
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    obs, _ = env.reset(seed=seed)
    states, next_states = [], []
    for _ in range(count):
        action = np.where(rng.random(len(low)) < 0.5, low, high).astype(env.action_space.dtype)
        next_obs, _, terminated, truncated, _ = env.step(action)
        states.append(obs)
        next_states.append(next_obs)
        obs = env.reset()[0] if terminated or truncated else next_obs
    env.close()
    as_tensor = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    return as_tensor(states), as_tensor(next_states)


def reward_probe(
    phi: Phi,
    expert: tuple[Tensor, Tensor],
    uniform: tuple[Tensor, Tensor],
    saturated: tuple[Tensor, Tensor],
    config: CriticConfig | None = None,
    seed: int = 0,
) -> dict[str, float]:
    """Fit a critic LWAIL's way (its pretraining: `pretrain_steps` full-batch Adam steps, expert
    pairs against uniform-random-action pairs) and compare the pseudo-reward sigmoid(-f) it pays
    to saturated random actions, which it never saw, with what it pays the expert's pairs.
    `saturated_over_expert` near 1: the critic cannot tell thrashing from the expert."""
    config = config or CriticConfig()
    generator = torch.Generator().manual_seed(seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        critic = Critic(phi.dim, config.hidden, config.input_form)
    optimizer = torch.optim.Adam(critic.parameters(), lr=config.lr)
    with torch.no_grad():
        embedded = {
            name: critic.pair_input(phi(s), phi(s_next))
            for name, (s, s_next) in {
                "expert": expert,
                "uniform": uniform,
                "saturated": saturated,
            }.items()
        }
    x_expert = embedded["expert"][
        torch.randint(len(embedded["expert"]), (len(embedded["uniform"]),), generator=generator)
    ]
    for _ in range(config.pretrain_steps):
        loss, _ = critic_loss(critic, x_expert, embedded["uniform"], config.gp_coef, generator)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        reward = {
            name: float(critic.reward_transform(critic(x)).mean()) for name, x in embedded.items()
        }
    return {
        "reward_expert": reward["expert"],
        "reward_uniform": reward["uniform"],
        "reward_saturated": reward["saturated"],
        "saturated_over_expert": reward["saturated"] / reward["expert"],
    }


@dataclass(frozen=True)
class Threshold:
    """A number's bound for a trained embedding: `value < bound` (or `>`, with `above`)."""

    key: str
    bound: float
    above: bool = False

    def passes(self, numbers: dict[str, float]) -> bool:
        value = numbers[self.key]
        return value > self.bound if self.above else value < self.bound

    def describe(self) -> str:
        return f"{self.key} {'>' if self.above else '<'} {self.bound:g}"


THRESHOLDS = (
    Threshold("cka_to_init", 0.45),
    Threshold("step_over_raw", 0.875),
)
"""A trained embedding passes both. Calibrated on the authors' released encoders (CKA to init
0.02-0.28, step over raw 0.42-0.83 on HalfCheetah, Hopper, Walker2d) and the 20k-step ones
(0.56-0.82 and 0.90-1.05): lwail/bundled/encoders/README.md gives every encoder's numbers.
Walker2d sets both bounds (the authors' 0.28 and 0.83 against the 20k one's 0.56 and 0.90). The
reward probe is reported but decides nothing: fitted against uniform random actions alone, it pays
saturated actions little on every encoder (Hopper: 0.048 of the expert's reward on the authors' phi,
0.064 on the 20k one)."""


def check_numbers(
    phi: Phi, task: Task, random_data: Transitions, expert: Transitions | None
) -> dict[str, float]:
    """Every number of the check; the reward probe's only where expert data exist."""
    probe = ProbeStates.sample(
        random_data.observations, random_data.next_observations, velocity_count(task)
    )
    numbers = embedding_numbers(phi, probe)
    numbers["step_over_raw"] = numbers["step_ratio"] / numbers["raw_step_ratio"]
    if expert is not None:
        uniform = random_data_pairs(random_data)
        expert_pairs = (
            torch.as_tensor(expert.observations),
            torch.as_tensor(expert.next_observations),
        )
        numbers.update(reward_probe(phi, expert_pairs, uniform, saturated_pairs(task)))
    return numbers


def random_data_pairs(data: Transitions, count: int = PROBE_PAIRS) -> tuple[Tensor, Tensor]:
    """`count` uniform-random-action pairs of the random dataset, drawn by seed 1."""
    index = np.sort(
        np.random.default_rng(1).choice(len(data), min(count, len(data)), replace=False)
    )
    return torch.as_tensor(data.observations[index]), torch.as_tensor(data.next_observations[index])


def verdict(numbers: dict[str, float]) -> tuple[bool, list[str]]:
    """(passes, the thresholds it fails); a threshold whose number was not measured is skipped."""
    failed = [t.describe() for t in THRESHOLDS if t.key in numbers and not t.passes(numbers)]
    return not failed, failed
