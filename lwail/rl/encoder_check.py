"""Does an encoder phi embed the task's dynamics, or is it still, in effect, its random init?

An ICVF trained too briefly (20k steps) stays close to the random network it started from, and
LWAIL on it fails where it learns with a trained one (docs/algorithm.md, "ICVF budget"). These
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
    sensitivity = jacobian.norm(dim=1).mean(0) * probe.obs.std(0)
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
