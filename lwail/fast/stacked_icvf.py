"""ICVF's update with the ensemble stacked: the fast path of `lwail.rl.icvf.ICVF`, equal to it.

The reference runs each member's five networks (phi, psi, T, A, B) one after another, and its
target side calls `combine` three times. Here each network's members are one (E, in, out)
weight, so a layer is one batched matmul for the whole ensemble, and the target side computes
each A and B product once: A(T(psi(z)) * phi(s')) serves both V(s', s+, z) and V(s', z, z), and
B(T(psi(z)) * psi(z)) serves both V(s', z, z) and V(s, z, z). Same parameters (transposed), same
loss, same Adam (elementwise, so one over stacked tensors is one per member):
tests/test_icvf.py holds the two to 1e-6 over 100 steps.

What bounds it on a CPU is float32 matmul: a step is about 2 GFLOP (batch 256, 256-wide), and
MKL runs these shapes near the core's peak, so what is left to win is the work around them
(bench/icvf.py measures both implementations in one run).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lwail.rl.icvf import ICVF, ICVFBatch, ICVFConfig, Phi, expectile_loss, gradient_step

HEADS = ("phi", "psi", "T", "A", "B")
"""Each member's networks, in `MultilinearVF`'s attribute names."""


class StackedNet(nn.Module):
    """E networks of one shape, Linear-GELU-...(-GELU), as (E, in, out) weights and (E, 1, out)
    biases: `forward` maps (B, in), shared by the members, or (E, B, in) to (E, B, out)."""

    def __init__(self, nets: Sequence[nn.Module]) -> None:
        super().__init__()
        linears = [[m for m in net.modules() if isinstance(m, nn.Linear)] for net in nets]
        self.weights = nn.ParameterList(
            torch.stack([member[i].weight.detach().t() for member in linears]).contiguous()
            for i in range(len(linears[0]))
        )
        self.biases = nn.ParameterList(
            torch.stack([member[i].bias.detach() for member in linears]).unsqueeze(1).clone()
            for i in range(len(linears[0]))
        )
        modules = list(nets[0].modules())
        self.activate_final = any(isinstance(m, nn.GELU) for m in modules[-1:])

    def forward(self, x: Tensor) -> Tensor:
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(bias, x.expand(weight.shape[0], *x.shape[-2:]), weight)
            if i < last or self.activate_final:
                x = F.gelu(x)
        return x

    def member(self, index: int) -> list[tuple[Tensor, Tensor]]:
        """Member `index`'s layers as nn.Linear holds them: ((out, in) weight, (out,) bias)."""
        return [
            (weight[index].t().contiguous(), bias[index, 0].clone())
            for weight, bias in zip(self.weights, self.biases, strict=True)
        ]


class StackedVF(nn.Module):
    """The ensemble's five networks, each stacked over its members."""

    def __init__(self, members: nn.ModuleList) -> None:
        super().__init__()
        for head in HEADS:
            setattr(self, head, StackedNet([getattr(member, head) for member in members]))


class StackedICVF(nn.Module):
    """`ICVF` with stacked members and targets: `update(batch) -> dict[str, Tensor]`, the same
    stats as the reference's."""

    def __init__(self, reference: ICVF) -> None:
        super().__init__()
        self.config: ICVFConfig = reference.config
        self.obs_dim = reference.phi.obs_dim
        self.members = StackedVF(reference.members)
        self.targets = StackedVF(reference.targets)
        self.targets.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.members.parameters(), lr=self.config.lr, fused=True)

    def phi(self, index: int = 0) -> Phi:
        """Member `index`'s phi as a plain `Phi` (what LWAIL loads), a copy."""
        with torch.random.fork_rng(devices=[]):  # its init, overwritten below, draws nothing
            phi = Phi(self.obs_dim, self.config.hidden).to(self.members.phi.weights[0].device)
        layers = [m for m in phi.net if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for linear, (weight, bias) in zip(layers, self.members.phi.member(index), strict=True):
                linear.weight.copy_(weight)
                linear.bias.copy_(bias)
        return phi

    def values(self, s: Tensor, s_plus: Tensor, z: Tensor) -> Tensor:
        """V_i(s, s+, z) of every member: (B, obs) x3 -> (E, B)."""
        m = self.members
        t_z = m.T(m.psi(z))
        return (m.A(t_z * m.phi(s)) * m.B(t_z * m.psi(s_plus))).sum(-1)

    def loss(self, batch: ICVFBatch) -> tuple[Tensor, dict[str, Tensor]]:
        """`lwail.rl.icvf.icvf_loss`, every member at once: values are (E, B)."""
        c = self.config
        reward = batch.outcome_reached - 1.0
        mask = 1.0 - batch.outcome_reached
        reward_z = batch.intent_reached - 1.0
        mask_z = 1.0 - batch.intent_reached
        n = batch.obs.shape[0]
        goals = torch.cat([batch.outcome, batch.intent])
        with torch.no_grad():
            t = self.targets
            phi_s, phi_next = t.phi(torch.cat([batch.obs, batch.next_obs])).split(n, dim=1)
            psi_plus, psi_z = t.psi(goals).split(n, dim=1)
            t_z = t.T(psi_z)
            a_s, a_next = t.A(torch.cat([t_z * phi_s, t_z * phi_next], 1)).split(n, dim=1)
            b_plus, b_z = t.B(torch.cat([t_z * psi_plus, t_z * psi_z], 1)).split(n, dim=1)
            next_q = (a_next * b_plus).sum(-1)
            next_vz = (a_next * b_z).sum(-1)
            vz = (a_s * b_z).sum(-1)
            advantage = reward_z + c.gamma * mask_z * next_vz.min(0).values - vz.mean(0)
        m = self.members
        psi_plus, psi_z = m.psi(goals).split(n, dim=1)
        t_z = m.T(psi_z)
        value = (m.A(t_z * m.phi(batch.obs)) * m.B(t_z * psi_plus)).sum(-1)
        target = reward + c.gamma * mask * next_q
        loss = torch.zeros((), device=value.device)
        for member_target, member_value in zip(target, value, strict=True):
            loss = loss + expectile_loss(advantage, member_target - member_value, c.expectile)
        info = {
            "icvf/loss": loss.detach(),
            "icvf/value": value.detach().mean(),
            "icvf/advantage": advantage.mean(),
        }
        return loss, info

    def update(self, batch: ICVFBatch) -> dict[str, Tensor]:
        """One gradient step and target update, as `ICVF.update`."""
        loss, info = self.loss(batch)
        gradient_step(self.optimizer, loss, self.members, self.targets, self.config.tau)
        return info

    def training_state(self) -> dict[str, Any]:
        """Networks, targets and optimizer: what a checkpoint needs besides the sampler."""
        return {
            "members": self.members.state_dict(),
            "targets": self.targets.state_dict(),
            "optimizer": self.optimizer.state_dict(),
        }

    def load_training_state(self, state: dict[str, Any]) -> None:
        self.members.load_state_dict(state["members"])
        self.targets.load_state_dict(state["targets"])
        self.optimizer.load_state_dict(state["optimizer"])
