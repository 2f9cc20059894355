"""K seeds' TD3 (`StackedTD3`) and LWAIL critics (`StackedCritics`) as stacked networks, so
that one process trains K seeds.

Each seed's TD3 (`lwail.rl.td3.TD3`) is built exactly as a separate run builds it, then its
networks are stacked: a layer's weights become (K, out, in), and the K seeds' batches go through
one batched matmul (`torch.baddbmm`) per layer instead of K small ones. Nothing is shared: the
K losses are summed, and since no parameter belongs to two seeds, each seed's gradient is the
gradient of its own loss; Adam is elementwise, so one Adam over the stacked tensors is K
independent Adams. Each seed keeps its own generator for the target-policy noise.

Evaluating uses seed k's slice of the weights through `F.linear`, the very op a separate run's
`nn.Linear` calls, so a seed's scores are those of its separate run with the same weights. The
loop's acting (`act_each`) runs all seeds' observations through one batched matmul per layer,
as the update does: one call per step, whatever K, equal to the separate runs' actions up to
float rounding.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lwail.rl.critic import Critic, pair_input
from lwail.rl.nets import forward, linear_layers
from lwail.rl.td3 import TD3, Actor, Batch, TD3Config, TD3Update


class StackedMLP(nn.Module):
    """K MLPs of one shape (Linear-ReLU-...-Linear) as (K, out, in) weights and (K, out) biases."""

    def __init__(self, members: Sequence[nn.Sequential]) -> None:
        super().__init__()
        layers = [[m for m in member if isinstance(m, nn.Linear)] for member in members]
        self.weights = nn.ParameterList(
            torch.stack([seed[i].weight.detach() for seed in layers]).clone()
            for i in range(len(layers[0]))
        )
        self.biases = nn.ParameterList(
            torch.stack([seed[i].bias.detach() for seed in layers]).clone()
            for i in range(len(layers[0]))
        )

    def layers(self) -> list[tuple[Tensor, Tensor]]:
        """The (K, out, in) weights and (K, out) biases, layer by layer (`lwail.rl.nets.Layers`)."""
        return list(zip(self.weights, self.biases, strict=True))

    def member(self, k: int, x: Tensor) -> Tensor:
        """Seed k's network alone on (B, in) or (in,) inputs, as its nn.Sequential computes it."""
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = F.linear(x, weight[k], bias[k])
            if i < last:
                x = torch.relu(x)
        return x


class StackedTD3(TD3Update):
    """The TD3 update of K seeds at once; seed k's numbers are those of `agents[k]` trained
    alone, up to the float rounding of batched matmuls."""

    def __init__(self, agents: Sequence[TD3], generators: Sequence[torch.Generator]) -> None:
        first = agents[0]
        self.config: TD3Config = first.config
        self.max_action = first.actor.max_action
        self.generators = list(generators)
        self.actor = StackedMLP([a.actor.net for a in agents])
        self.q1 = StackedMLP([a.critic.q1 for a in agents])
        self.q2 = StackedMLP([a.critic.q2 for a in agents])
        self.actor_target = StackedMLP([a.actor_target.net for a in agents]).requires_grad_(False)
        self.q1_target = StackedMLP([a.critic_target.q1 for a in agents]).requires_grad_(False)
        self.q2_target = StackedMLP([a.critic_target.q2 for a in agents]).requires_grad_(False)
        c = self.config
        fused = first.actor_optimizer.defaults.get("fused") or False
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), c.actor_lr, fused=fused)
        critic = [*self.q1.parameters(), *self.q2.parameters()]
        self.critic_optimizer = torch.optim.Adam(critic, c.critic_lr, fused=fused)
        self.updates = 0
        nets = {
            "actor": self.actor,
            "q1": self.q1,
            "q2": self.q2,
            "actor_target": self.actor_target,
            "q1_target": self.q1_target,
            "q2_target": self.q2_target,
        }
        self.layers = {name: net.layers() for name, net in nets.items()}
        self.compile_steps(first.compile_mode, first.hand_gradients)

    def __len__(self) -> int:
        return len(self.generators)

    def act(self, k: int, obs: Tensor) -> Tensor:
        """Seed k's deterministic action for (B, obs) or (obs,) observations."""
        with torch.no_grad():
            return self.max_action * torch.tanh(self.actor.member(k, obs))

    def act_each(self, obs: Tensor) -> Tensor:
        """(K, act): seed k's deterministic action for row k of the (K, obs) `obs`, all seeds
        in one batched matmul per layer."""
        with torch.no_grad():
            return self.policy("actor", obs[:, None])[:, 0]

    def actor_of(self, k: int) -> Actor:
        """Seed k's policy as a plain `Actor` (to save it or roll it out)."""
        obs_dim = self.actor.weights[0].shape[2]
        act_dim = self.actor.weights[-1].shape[1]
        actor = Actor(obs_dim, act_dim, self.max_action, self.config.hidden)
        linears = [m for m in actor.net if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for layer, weight, bias in zip(
                linears, self.actor.weights, self.actor.biases, strict=True
            ):
                layer.weight.copy_(weight[k])
                layer.bias.copy_(bias[k])
        return actor

    def update(self, batch: Batch) -> list[dict[str, Tensor]]:
        """One TD3 update of every seed, seed k on row k of the (K, B, ...) `batch` with its
        own target noise; returns each seed's stats (0-d tensors, left on the device)."""
        noise = torch.stack(
            [
                torch.randn(batch.actions.shape[1:], generator=g, device=batch.actions.device)
                for g in self.generators
            ]
        )
        columns = self.gradient_steps(batch, noise)
        return [{key: column[k] for key, column in columns.items()} for k in range(len(self))]


class StackedCritics:
    """K critics of one shape as one: row k of (K, B, 2d) inputs goes through critic k, with
    one batched matmul per layer (`lwail.rl.nets.forward`) instead of K small ones.

    A snapshot of the K critics' weights, for scoring without gradients: rebuild it after any
    of them is updated. Row k is critic k's f up to the float rounding of batched matmuls.
    """

    def __init__(self, critics: Sequence[Critic]) -> None:
        self.input_form = critics[0].input_form
        self.reward_transform = critics[0].reward_transform
        per_critic = [linear_layers(c.net) for c in critics]
        self.layers = [
            (
                torch.stack([w.detach() for w, _ in layer]),
                torch.stack([b.detach() for _, b in layer]),
            )
            for layer in zip(*per_critic, strict=True)
        ]

    @staticmethod
    def can_stack(critics: Sequence[Critic]) -> bool:
        """The critics share an input form, a reward transform and their layers' shapes."""
        shapes = [
            (c.input_form, c.reward_transform, [p.shape for p in c.parameters()]) for c in critics
        ]
        return all(shape == shapes[0] for shape in shapes)

    def pair_input(self, phi_s: Tensor, phi_next: Tensor) -> Tensor:
        """(K, B, d), (K, B, d) -> (K, B, 2d)."""
        return pair_input(phi_s, phi_next, self.input_form)

    def __call__(self, x: Tensor) -> Tensor:
        """(K, B, 2d) -> (K, B)."""
        with torch.no_grad():
            return forward(self.layers, x)[0].squeeze(-1)
