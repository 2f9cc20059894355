"""Soft actor-critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications"),
the learner of PWIL as the paper ran it (`baselines.pwil`).

Twin Q networks, each regressed onto r + gamma (1 - terminated) (min of the two target Qs at
(s', a') - alpha log pi(a'|s')), a' ~ pi(.|s'); the targets follow softly (tau) every update;
the actor minimizes E[alpha log pi(a|s) - min Q(s, a)]; the temperature alpha is learned, its
log stepped toward the target entropy (-|A| by default). One step of each per update, in that
order.

The networks are IQ-Learn's (`baselines.iqlearn`): a tanh-squashed Gaussian actor whose log
std is squashed into its bounds, and Q(s, a) MLPs, ReLU, orthogonal init. The update never
samples a buffer or touches an env; `SACLearner` puts it on the off-policy loop
(`lwail.training.loop`), which does.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from baselines.iqlearn import QNetwork, SquashedGaussianActor
from lwail.rl.td3 import Batch
from lwail.training.loop import Stats

STATE_PARTS = ("actor", "q", "q_target", "actor_optimizer", "q_optimizer", "temperature_optimizer")
"""What SAC's `state_dict` holds besides its log temperature and generator."""


def min_q(qs: nn.ModuleList, obs: Tensor, actions: Tensor) -> Tensor:
    """The smaller of the twin Qs, (B,): the clipped double-Q estimate."""
    return torch.min(qs[0](obs, actions), qs[1](obs, actions))


class SAC:
    """The actor, the twin Qs and their targets, the log temperature, their optimizers."""

    def __init__(
        self,
        *,
        obs_dim: int,
        act_dim: int,
        max_action: float,
        hidden: tuple[int, ...],
        actor_lr: float,
        critic_lr: float,
        temperature_lr: float,
        initial_temperature: float,
        target_entropy: float,
        gamma: float,
        tau: float,
        log_std_bounds: tuple[float, float],
        device: torch.device | str,
        generator: torch.Generator,
    ) -> None:
        self.gamma, self.tau, self.target_entropy = gamma, tau, target_entropy
        self.generator = generator
        self.actor = SquashedGaussianActor(obs_dim, act_dim, hidden, max_action, log_std_bounds).to(
            device
        )
        self.q = nn.ModuleList([QNetwork(obs_dim, act_dim, hidden) for _ in range(2)]).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.log_temperature = torch.tensor(
            math.log(initial_temperature), device=device, requires_grad=True
        )
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=actor_lr)
        self.q_optimizer = torch.optim.Adam(self.q.parameters(), lr=critic_lr)
        self.temperature_optimizer = torch.optim.Adam([self.log_temperature], lr=temperature_lr)

    def act(self, obs: Tensor) -> Tensor:
        """An exploratory action, a ~ pi(.|s), for (obs,) or (B, obs) observations: (B, act)."""
        with torch.no_grad():
            return self.actor.sample(obs.reshape(-1, obs.shape[-1]), self.generator)[0]

    def deterministic(self, obs: Tensor) -> Tensor:
        """The evaluation action max_action * tanh(mu(s))."""
        with torch.no_grad():
            return self.actor.deterministic(obs)

    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One step of the twin Qs, the actor and the temperature on a (B, ...) batch, then the
        targets' soft update. Stats as 0-d tensors (no device sync per step)."""
        temperature = self.log_temperature.exp().detach()
        with torch.no_grad():
            next_actions, next_log_prob = self.actor.sample(batch.next_obs, self.generator)
            next_v = (
                min_q(self.q_target, batch.next_obs, next_actions) - temperature * next_log_prob
            )
            target = batch.rewards + self.gamma * (1.0 - batch.terminated) * next_v
        q1, q2 = (q(batch.obs, batch.actions) for q in self.q)
        q_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self.q_optimizer.zero_grad(set_to_none=True)
        q_loss.backward()
        self.q_optimizer.step()

        actions, log_prob = self.actor.sample(batch.obs, self.generator)
        self.q.requires_grad_(False)  # the actor's loss needs dQ/da only, not Q's weight grads
        actor_loss = (temperature * log_prob - min_q(self.q, batch.obs, actions)).mean()
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optimizer.step()
        self.q.requires_grad_(True)

        temperature_loss = -(
            self.log_temperature * (log_prob.detach() + self.target_entropy)
        ).mean()
        self.temperature_optimizer.zero_grad(set_to_none=True)
        temperature_loss.backward()
        self.temperature_optimizer.step()
        with torch.no_grad():
            torch._foreach_lerp_(
                list(self.q_target.parameters()), list(self.q.parameters()), self.tau
            )
        return {
            "sac/critic_loss": q_loss.detach(),
            "sac/actor_loss": actor_loss.detach(),
            "sac/temperature": temperature,
            "sac/entropy": -log_prob.detach().mean(),
            "sac/q": q1.detach().mean(),
        }

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimizers, the log temperature and the generator's state."""
        return {
            **{name: getattr(self, name).state_dict() for name in STATE_PARTS},
            "log_temperature": self.log_temperature.detach().clone(),
            "generator": self.generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in STATE_PARTS:
            getattr(self, name).load_state_dict(state[name])
        with torch.no_grad():
            self.log_temperature.copy_(state["log_temperature"])
        self.generator.set_state(state["generator"])


class SACLearner:
    """One SAC as the off-policy loop's `Learner`: it explores with samples of pi (no noise
    added: pi's own spread explores) and is evaluated on pi's mode."""

    name = "SAC"

    def __init__(self, agent: SAC) -> None:
        self.agent, self.generators = agent, [agent.generator]

    def act(self, k: int, obs: Tensor) -> Tensor:
        return self.agent.deterministic(obs)

    def explore(self, obs: Tensor, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        return self.agent.act(obs).cpu().numpy()

    def update(self, batch: Batch) -> Sequence[Stats]:
        return [self.agent.update(batch)]
