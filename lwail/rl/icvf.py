"""ICVF: intention-conditioned value functions, pretrained on task-agnostic random data.

V(s, s+, z) = sum(A(T(psi(z)) * phi(s)) * B(T(psi(z)) * psi(s+))), the low-rank multilinear form
of the reference release, in an ensemble of 2, trained with IQL's expectile loss (appendix
Eq. 12). Downstream LWAIL keeps only phi of the first member, frozen.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor, nn

from lwail.bounds import DISCOUNT, POSITIVE, PROBABILITY, Bound, FieldBounds
from lwail.errors import UserError, first_line
from lwail.io import write_with
from lwail.rl.nets import mlp

ENCODER_KIND = "lwail-icvf-phi"


@dataclass(frozen=True)
class ICVFConfig:
    """ICVF pretraining as the official ICVF and the release set it (docs/algorithm.md, step 1)."""

    hidden: tuple[int, ...] = (256, 256)
    """phi, psi and T widths (Table 3: [256, 256])."""
    ensemble: int = 2
    gamma: float = 0.99
    expectile: float = 0.9
    """alpha of Eq. 12: weight of positive-advantage errors."""
    tau: float = 0.005
    """Soft target update rate, every step."""
    lr: float = 3e-4
    batch_size: int = 256
    p_current_goal: float = 0.2
    p_trajectory_goal: float = 0.5
    p_random_goal: float = 0.3
    p_same_goal: float = 0.5
    """Probability that the outcome s+ is set to the intent z."""

    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(("hidden", "ensemble", "lr", "batch_size"), POSITIVE),
        **dict.fromkeys(("gamma", "tau"), DISCOUNT),
        "expectile": Bound(0, 1, open_low=True, open_high=True),
        **dict.fromkeys(
            ("p_current_goal", "p_trajectory_goal", "p_random_goal", "p_same_goal"), PROBABILITY
        ),
    }


class Phi(nn.Module):
    """The state encoder phi, (B, obs) -> (B, d): Linear-GELU-Linear-GELU (the authors' port).

    Its state dict has keys `net.0.*`, `net.2.*`, the released encoders' format.
    """

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (256, 256)) -> None:
        super().__init__()
        self.obs_dim = obs_dim
        self.dim = hidden[-1]
        self.net = mlp(obs_dim, hidden, None, nn.GELU, activate_final=True)

    def forward(self, obs: Tensor) -> Tensor:
        return self.net(obs)


class MultilinearVF(nn.Module):
    """One ensemble member: V(s, s+, z) with its own phi, psi, T, A and B."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        d = hidden[-1]
        self.phi = Phi(obs_dim, hidden)
        self.psi = Phi(obs_dim, hidden)
        self.T = mlp(d, hidden, None, nn.GELU, activate_final=True)
        self.A = nn.Linear(d, d)
        self.B = nn.Linear(d, d)

    def combine(self, phi_s: Tensor, psi_plus: Tensor, t_z: Tensor) -> Tensor:
        """V from precomputed parts: (B, d) x3 -> (B,)."""
        return (self.A(t_z * phi_s) * self.B(t_z * psi_plus)).sum(-1)

    def forward(self, s: Tensor, s_plus: Tensor, z: Tensor) -> Tensor:
        return self.combine(self.phi(s), self.psi(s_plus), self.T(self.psi(z)))


@dataclass(frozen=True)
class ICVFBatch:
    """(B, obs) states and (B,) float indicators 1[s == s+], 1[s == z] (by dataset index)."""

    obs: Tensor
    next_obs: Tensor
    outcome: Tensor
    intent: Tensor
    outcome_reached: Tensor
    intent_reached: Tensor


def expectile_loss(advantage: Tensor, diff: Tensor, expectile: float) -> Tensor:
    """mean(|alpha - 1[adv < 0]| * diff^2): IQL's asymmetric weighting (Eq. 12)."""
    weight = torch.where(advantage >= 0, expectile, 1.0 - expectile)
    return (weight * diff.pow(2)).mean()


def icvf_loss(
    members: nn.ModuleList, targets: nn.ModuleList, batch: ICVFBatch, gamma: float, expectile: float
) -> tuple[Tensor, dict[str, Tensor]]:
    """Sum over members of the expectile loss on the TD error of V_i(s, s+, z) (docs/algorithm.md).

    r = 1[s == s+] - 1, m = 1 - 1[s == s+]; q_i = r + gamma m Vbar_i(s', s+, z);
    adv = r_z + gamma m_z min_i Vbar_i(s', z, z) - mean_i Vbar_i(s, z, z).
    """
    reward = batch.outcome_reached - 1.0
    mask = 1.0 - batch.outcome_reached
    reward_z = batch.intent_reached - 1.0
    mask_z = 1.0 - batch.intent_reached
    n = batch.obs.shape[0]
    states = torch.cat([batch.obs, batch.next_obs])
    goals = torch.cat([batch.outcome, batch.intent])
    with torch.no_grad():
        next_q, next_vz, vz = [], [], []
        for target in targets:
            # one pass per network over stacked inputs: larger matmuls, fewer calls
            phi_s, phi_next = target.phi(states).split(n)
            psi_plus, psi_z = target.psi(goals).split(n)
            t_z = target.T(psi_z)
            next_q.append(target.combine(phi_next, psi_plus, t_z))
            next_vz.append(target.combine(phi_next, psi_z, t_z))
            vz.append(target.combine(phi_s, psi_z, t_z))
        advantage = (
            reward_z + gamma * mask_z * torch.stack(next_vz).min(0).values - torch.stack(vz).mean(0)
        )
    loss = torch.zeros((), device=batch.obs.device)
    values = []
    for member, next_value in zip(members, next_q, strict=True):
        psi_plus, psi_z = member.psi(goals).split(n)
        value = member.combine(member.phi(batch.obs), psi_plus, member.T(psi_z))
        loss = loss + expectile_loss(
            advantage, reward + gamma * mask * next_value - value, expectile
        )
        values.append(value)
    info = {
        "icvf/loss": loss.detach(),
        "icvf/value": torch.stack(values).detach().mean(),
        "icvf/advantage": advantage.mean(),
    }
    return loss, info


class GoalSampler:
    """Samples (s, s', s+, z) batches from flat transitions, official-ICVF style.

    Goals for both s+ and z come from s's own trajectory: with p 0.2 s itself, p 0.5 a state
    uniform in (s, end of trajectory], p 0.3 any dataset state; then s+ := z with p 0.5.
    """

    def __init__(
        self,
        observations: np.ndarray,
        next_observations: np.ndarray,
        trajectory_ends: np.ndarray,
        config: ICVFConfig,
        rng: np.random.Generator,
        device: torch.device | str = "cpu",
    ) -> None:
        """`trajectory_ends[i]` is True where transition i is its trajectory's last."""
        if len(observations) == 0:
            raise UserError("ICVF needs a non-empty dataset")
        ends = np.flatnonzero(trajectory_ends)
        if len(ends) == 0 or ends[-1] != len(observations) - 1:
            ends = np.append(ends, len(observations) - 1)
        # index of the final state of each transition's trajectory
        self.final_index = ends[np.searchsorted(ends, np.arange(len(observations)))]
        self.obs = torch.as_tensor(observations, dtype=torch.float32, device=device)
        self.next_obs = torch.as_tensor(next_observations, dtype=torch.float32, device=device)
        self.config = config
        self.rng = rng
        self.device = device

    def _goals(self, index: np.ndarray) -> np.ndarray:
        c, n = self.config, len(self.final_index)
        final = self.final_index[index]
        distance = self.rng.random(len(index))
        along_trajectory = np.round(
            np.minimum(index + 1, final) * distance + final * (1 - distance)
        ).astype(np.int64)
        goal = self.rng.integers(0, n, len(index))
        p_traj = c.p_trajectory_goal / (1.0 - c.p_current_goal)
        goal = np.where(self.rng.random(len(index)) < p_traj, along_trajectory, goal)
        return np.where(self.rng.random(len(index)) < c.p_current_goal, index, goal)

    def sample(self, batch_size: int) -> ICVFBatch:
        index = self.rng.integers(0, len(self.final_index), batch_size)
        intent = self._goals(index)
        outcome = self._goals(index)
        outcome = np.where(self.rng.random(batch_size) < self.config.p_same_goal, intent, outcome)
        as_float = lambda mask: torch.as_tensor(mask, dtype=torch.float32, device=self.device)  # noqa: E731
        return ICVFBatch(
            obs=self.obs[index],
            next_obs=self.next_obs[index],
            outcome=self.obs[outcome],
            intent=self.obs[intent],
            outcome_reached=as_float(outcome == index),
            intent_reached=as_float(intent == index),
        )


def gradient_step(
    optimizer: torch.optim.Optimizer,
    loss: Tensor,
    members: nn.Module,
    targets: nn.Module,
    tau: float,
) -> None:
    """One optimizer step on `loss`, then every target parameter moved `tau` of the way to its
    member's (the soft update, every step)."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    with torch.no_grad():
        torch._foreach_lerp_(list(targets.parameters()), list(members.parameters()), tau)


class ICVF(nn.Module):
    """The ensemble, its target copy and the optimizer: `update(batch) -> dict[str, float]`."""

    def __init__(self, obs_dim: int, config: ICVFConfig) -> None:
        super().__init__()
        self.config = config
        self.members = nn.ModuleList(
            MultilinearVF(obs_dim, config.hidden) for _ in range(config.ensemble)
        )
        self.targets = nn.ModuleList(
            MultilinearVF(obs_dim, config.hidden) for _ in range(config.ensemble)
        )
        self.targets.load_state_dict(self.members.state_dict())
        self.targets.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.members.parameters(), lr=config.lr, fused=True)

    @property
    def phi(self) -> Phi:
        return self.members[0].phi

    def update(self, batch: ICVFBatch) -> dict[str, Tensor]:
        """One gradient step and target update; the step's stats as 0-d tensors, left on the
        device (a read per step would wait for a GPU's queued kernels)."""
        loss, info = icvf_loss(
            self.members, self.targets, batch, self.config.gamma, self.config.expectile
        )
        gradient_step(self.optimizer, loss, self.members, self.targets, self.config.tau)
        return info


def save_encoder(phi: Phi, path: str | os.PathLike[str], metadata: dict[str, Any]) -> None:
    """Save phi as {"kind", "obs_dim", "hidden", "metadata", "state_dict"}, atomically."""
    payload = {
        "kind": ENCODER_KIND,
        "obs_dim": phi.obs_dim,
        "hidden": [phi.net[0].out_features, phi.dim],
        "metadata": metadata,
        "state_dict": phi.state_dict(),
    }
    write_with(path, lambda tmp: torch.save(payload, tmp))


def load_encoder(path: str | os.PathLike[str], obs_dim: int | None = None) -> Phi:
    """Load a frozen phi: ours, or the authors' bare state dict (`net.0.*`, `net.2.*`).

    Loaded with `weights_only=True`: a checkpoint cannot run code. A checkpoint whose input
    size is not `obs_dim` is refused with both sizes.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"encoder file {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        raise UserError(f"cannot read encoder {path}: {first_line(exc)}") from None
    if isinstance(payload, dict) and payload.get("kind") == ENCODER_KIND:
        state = payload.get("state_dict")
    else:
        state = payload  # the authors' released format: a bare state dict
    if not isinstance(state, dict) or not all(isinstance(v, Tensor) for v in state.values()):
        raise UserError(f"{path} is not an encoder: expected a state dict with net.0.*, net.2.*")
    expected = {"net.0.weight", "net.0.bias", "net.2.weight", "net.2.bias"}
    if set(state) != expected:
        raise UserError(
            f"{path} has keys {sorted(state)}; an encoder has {sorted(expected)} "
            "(Linear-GELU-Linear-GELU)"
        )
    shapes = {key: tuple(state[key].shape) for key in sorted(expected)}
    first, second = shapes["net.0.weight"], shapes["net.2.weight"]
    if not (
        len(first) == len(second) == 2
        and shapes["net.0.bias"] == first[:1]
        and second[1:] == first[:1]
        and shapes["net.2.bias"] == second[:1]
    ):
        raise UserError(
            f"{path}: layer shapes {shapes} do not chain; an encoder is Linear(obs, h1)-GELU-"
            "Linear(h1, h2)-GELU (weights (h1, obs), (h2, h1), biases (h1,), (h2,))"
        )
    if 0 in first + second:  # a 0-unit layer embeds every state as the same point
        raise UserError(
            f"{path}: layer shapes {shapes} hold a layer of 0 units; an encoder's layers have "
            "at least one"
        )
    hidden, in_dim = (first[0], second[0]), first[1]
    if obs_dim is not None and in_dim != obs_dim:
        raise UserError(
            f"encoder {path} takes {in_dim}-dim observations but the task has {obs_dim}"
        )
    phi = Phi(in_dim, hidden)
    phi.load_state_dict(state)
    phi.requires_grad_(False)
    return phi.eval()
