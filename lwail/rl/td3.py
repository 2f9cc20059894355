"""TD3 (Fujimoto 2018) as sfujim/TD3 writes it, with the paper's settings (docs/algorithm.md).

Reused by LWAIL (on the pseudo-reward), by the TD3 baselines (true and sigmoid reward) and by
`lwail expert train`. The update never samples a buffer or touches an env: it takes a batch.
"""

from __future__ import annotations

import copy
import itertools
import math
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal, Protocol

import torch
from torch import Tensor, nn

from lwail.bounds import BUDGET, DISCOUNT, NON_NEGATIVE, POSITIVE, FieldBounds
from lwail.errors import UserError, first_line
from lwail.io import write_with
from lwail.rl.nets import Layers, forward, linear_layers, mlp

ACTOR_KIND = "lwail-td3-actor"
STATE_MODULES = (
    "actor",
    "critic",
    "actor_target",
    "critic_target",
    "actor_optimizer",
    "critic_optimizer",
)
"""What TD3's `state_dict` holds besides its counter and generator."""


@dataclass(frozen=True)
class TD3Config:
    """TD3's hyperparameters (Table 3 and TD3's paper)."""

    hidden: tuple[int, ...] = (256, 256)
    actor_lr: float = 3e-4
    critic_lr: float = 1e-3
    batch_size: int = 256
    gamma: float = 0.99
    tau: float = 0.005
    policy_noise: float = 0.2
    """Target policy smoothing noise std, in units of the action bound."""
    noise_clip: float = 0.5
    policy_delay: int = 2
    exploration_noise: float = 0.1
    """Gaussian exploration noise std, in units of the action bound."""
    buffer_size: int = 1_000_000

    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(
            ("hidden", "actor_lr", "critic_lr", "batch_size", "policy_delay"), POSITIVE
        ),
        **dict.fromkeys(("gamma", "tau"), DISCOUNT),
        **dict.fromkeys(("policy_noise", "noise_clip", "exploration_noise"), NON_NEGATIVE),
        "buffer_size": BUDGET,
    }


@dataclass(frozen=True)
class Batch:
    """A replay sample: (B, obs), (B, act), (B,) reward, (B, obs), (B,) terminated (1.0/0.0),
    and the (B,) buffer positions it came from (for per-transition caches)."""

    obs: Tensor
    actions: Tensor
    rewards: Tensor
    next_obs: Tensor
    terminated: Tensor
    index: Tensor | None = None

    @staticmethod
    def stack(batches: Sequence[Batch]) -> Batch:
        """K seeds' (B, ...) batches as one (K, B, ...) batch, as the stacked update takes."""
        index = [b.index for b in batches if b.index is not None]
        return Batch(
            torch.stack([b.obs for b in batches]),
            torch.stack([b.actions for b in batches]),
            torch.stack([b.rewards for b in batches]),
            torch.stack([b.next_obs for b in batches]),
            torch.stack([b.terminated for b in batches]),
            torch.stack(index) if len(index) == len(batches) else None,
        )

    def member(self, k: int) -> Batch:
        """Seed k's (B, ...) batch of a (K, B, ...) one, as views."""
        return Batch(
            self.obs[k],
            self.actions[k],
            self.rewards[k],
            self.next_obs[k],
            self.terminated[k],
            None if self.index is None else self.index[k],
        )


class Actor(nn.Module):
    """Deterministic policy: tanh-squashed MLP scaled to the action bound. (B, obs) -> (B, act)."""

    def __init__(self, obs_dim: int, act_dim: int, max_action: float, hidden: tuple[int, ...]):
        super().__init__()
        self.obs_dim, self.act_dim, self.max_action = obs_dim, act_dim, max_action
        self.hidden = tuple(hidden)
        self.net = mlp(obs_dim, hidden, act_dim)

    def forward(self, obs: Tensor) -> Tensor:
        return self.max_action * torch.tanh(self.net(obs))


class TwinCritic(nn.Module):
    """Q1 and Q2, each an MLP over concat(s, a) to a scalar; the update runs them as layers
    (`TD3Update.layers`)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.q1 = mlp(obs_dim + act_dim, hidden, 1)
        self.q2 = mlp(obs_dim + act_dim, hidden, 1)


def smoothed_action(
    policy_action: Tensor, noise: Tensor, policy_noise: float, noise_clip: float, bound: float
) -> Tensor:
    """Target policy smoothing: pi'(s') + clip(policy_noise * noise), clipped to the bound;
    `noise` standard normal, its scale and clip in units of the bound."""
    noise = (noise * (policy_noise * bound)).clamp(-noise_clip * bound, noise_clip * bound)
    return (policy_action + noise).clamp(-bound, bound)


def bootstrapped(
    rewards: Tensor, terminated: Tensor, gamma: float, q1: Tensor, q2: Tensor
) -> Tensor:
    """r + gamma (1 - terminated) min(Q'_1, Q'_2): clipped double-Q learning's target."""
    return rewards + gamma * (1.0 - terminated) * torch.min(q1, q2)


def adam(params: Iterator[nn.Parameter], lr: float, fused: bool) -> torch.optim.Adam:
    return torch.optim.Adam(params, lr=lr, fused=fused)


CompileMode = Literal["default", "reduce-overhead"]
"""torch.compile's modes we use: 'default' (fused kernels; CPU) and 'reduce-overhead' (the same,
replayed as CUDA graphs; GPU)."""


def compiled(function: Callable[..., Any], mode: CompileMode | None) -> Callable[..., Any]:
    """`function` under torch.compile in `mode`, or as it is when `mode` is None. Shapes are
    static (`dynamic=False`): a run's never change, and otherwise a second compile of one
    function (a guard failed) makes its sizes symbolic. Under torch 2.11, the GPU image's, that
    happened to `Adam.step` compiled for the second optimizer, and the new graph's guard read a
    scalar back on every call."""
    return function if mode is None else torch.compile(function, mode=mode, dynamic=False)


class HandGradients(Protocol):
    """TD3's gradients taken other than by autograd of its losses: `critic` and `actor` fill the
    `.grad` of the update's layers as `critic_loss(...).sum().backward()` and the actor's
    would, and return the same stats. `lwail.fast.backprop.HAND_GRADIENTS` is the one there is."""

    def critic(self, update: TD3Update, batch: Batch, noise: Tensor) -> tuple[Tensor, Tensor]: ...

    def actor(self, update: TD3Update, obs: Tensor) -> Tensor: ...


class TD3Update:
    """TD3's update of a learner whose networks are `layers`: `TD3`, or K seeds stacked
    (`lwail.fast.stacked.StackedTD3`), whose batches are (K, B, ...) and whose losses are (K,).

    The losses (`critic_loss`, `actor_loss`) define the update and autograd takes their
    gradients; with `hand_gradients` (`HandGradients`) they are written out instead, by a fast
    path that lives above this module (`lwail.fast.backprop`: faster on CPU, bench/README.md).
    Either is bound once, under torch.compile (`compile_mode`) or as it is."""

    config: TD3Config
    updates: int
    max_action: float
    critic_optimizer: torch.optim.Optimizer
    actor_optimizer: torch.optim.Optimizer
    layers: dict[str, Layers]
    """The networks as layers (`lwail.rl.nets`), set once by the learner: "actor", "q1", "q2",
    and their targets "actor_target", "q1_target", "q2_target"."""

    def policy(self, net: str, obs: Tensor) -> Tensor:
        """max_action tanh(net(obs)): the actor's (or its target's) action."""
        return self.max_action * torch.tanh(forward(self.layers[net], obs)[0])

    def q(self, net: str, x: Tensor) -> Tensor:
        """A critic's (or its target's) values of (..., B, obs + act) inputs, (..., B)."""
        return forward(self.layers[net], x)[0].squeeze(-1)

    def target(self, batch: Batch, noise: Tensor) -> Tensor:
        """r + gamma (1 - terminated) min_i Q'_i(s', clip(pi'(s') + clip(eps))), eps ~ N(0, sigma).

        `noise` is a standard normal draw shaped like the actions (drawn by the caller, with
        its seed's generator); noise and its clip scale with the action bound, and the noisy
        action is clipped to the bound.
        """
        c = self.config
        with torch.no_grad():
            next_action = smoothed_action(
                self.policy("actor_target", batch.next_obs),
                noise,
                c.policy_noise,
                c.noise_clip,
                self.max_action,
            )
            x_next = torch.cat([batch.next_obs, next_action], -1)
            next_q1, next_q2 = self.q("q1_target", x_next), self.q("q2_target", x_next)
            return bootstrapped(batch.rewards, batch.terminated, c.gamma, next_q1, next_q2)

    def critic_loss(self, batch: Batch, noise: Tensor) -> tuple[Tensor, Tensor]:
        """Both critics' mean squared TD errors against the target, and Q1's mean (a stat)."""
        target = self.target(batch, noise)
        x = torch.cat([batch.obs, batch.actions], -1)
        q1, q2 = self.q("q1", x), self.q("q2", x)
        losses = (q1 - target).square().mean(-1) + (q2 - target).square().mean(-1)
        return losses, q1.detach().mean(-1)

    def actor_loss(self, obs: Tensor) -> Tensor:
        """-Q1(s, pi(s)), averaged over the batch: the deterministic policy gradient's loss."""
        return -self.q("q1", torch.cat([obs, self.policy("actor", obs)], -1)).mean(-1)

    def update_targets(self) -> None:
        """Polyak averaging of the target networks toward the online ones."""
        nets = ("actor", "q1", "q2")
        online = [t for net in nets for pair in self.layers[net] for t in pair]
        targets = [t for net in nets for pair in self.layers[f"{net}_target"] for t in pair]
        with torch.no_grad():
            torch._foreach_lerp_(targets, online, self.config.tau)

    def compile_steps(self, mode: CompileMode | None, hand_gradients: HandGradients | None) -> None:
        """Bind the gradient functions, hand-written or autograd's, under torch.compile in
        `mode` or as they are. The optimizer steps and the target update stay eager: each is
        one multi-tensor kernel already (fused Adam, `_foreach_lerp_`), and dynamo does not
        trace fused Adam (compiled, it broke the graph there and ran it eagerly anyway)."""
        self.compile_mode, self.hand_gradients = mode, hand_gradients
        if hand_gradients is not None:
            # pure tensor code, no autograd: each compiles to one graph
            self._critic_gradients = compiled(
                lambda batch, noise: hand_gradients.critic(self, batch, noise), mode
            )
            self._actor_gradients = compiled(lambda obs: hand_gradients.actor(self, obs), mode)
        else:
            self._critic_loss = compiled(self.critic_loss, mode)
            self._actor_loss = compiled(self.actor_loss, mode)
            self._critic_gradients = self._autograd_critic_gradients
            self._actor_gradients = self._autograd_actor_gradients

    def _autograd_critic_gradients(self, batch: Batch, noise: Tensor) -> tuple[Tensor, Tensor]:
        critic_loss, q = self._critic_loss(batch, noise)
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.sum().backward()
        return critic_loss.detach(), q

    def _autograd_actor_gradients(self, obs: Tensor) -> Tensor:
        actor_loss = self._actor_loss(obs)
        self.actor_optimizer.zero_grad(set_to_none=True)
        # The critics are fixed in this step: only the actor's gradients are computed.
        actor_loss.sum().backward(inputs=[t for pair in self.layers["actor"] for t in pair])
        return actor_loss.detach()

    def gradient_steps(self, batch: Batch, noise: Tensor) -> dict[str, Tensor]:
        """One critic step on the critic loss of `batch` with this target noise; every
        `policy_delay` updates one actor step on the actor loss of its states and the target
        updates. The batch is (B, ...), or (K, B, ...) for K stacked seeds, whose (K,) losses
        are summed. Returns the step's stats, left on the device (no host sync per update)."""
        self.updates += 1
        critic_loss, q = self._kept(*self._critic_gradients(batch, noise))
        self.critic_optimizer.step()
        stats = {"td3/critic_loss": critic_loss, "td3/q": q}
        if self.updates % self.config.policy_delay == 0:
            stats["td3/actor_loss"] = self._kept(self._actor_gradients(batch.obs))[0]
            self.actor_optimizer.step()
            self.update_targets()
        return stats

    def _kept(self, *outputs: Tensor) -> tuple[Tensor, ...]:
        """A compiled step's outputs, copied where CUDA graphs would free them when the next
        compiled step starts (each call of one begins a new iteration)."""
        if self.compile_mode == "reduce-overhead":
            return tuple(t.clone() for t in outputs)
        return outputs


class TD3(TD3Update):
    """Networks, targets, optimizers and the update counter that times the policy delay."""

    def __init__(
        self,
        *,
        obs_dim: int,
        act_dim: int,
        max_action: float,
        config: TD3Config,
        device: torch.device | str = "cpu",
        generator: torch.Generator | None = None,
        fused: bool = True,
        compile_mode: CompileMode | None = None,
        hand_gradients: HandGradients | None = None,
    ) -> None:
        """`fused`: Adam's fused kernel (one pass over all parameters). `compile_mode`: compute
        the gradients under torch.compile. `hand_gradients`: the gradients written out
        (`lwail.fast.backprop.HAND_GRADIENTS`, the fast loop's) rather than autograd's of
        `critic_loss` and `actor_loss`, which define them. Tests show each matches the plain
        per-op autograd path to float tolerance."""
        self.config = config
        self.generator = generator
        self.actor = Actor(obs_dim, act_dim, max_action, config.hidden).to(device)
        self.critic = TwinCritic(obs_dim, act_dim, config.hidden).to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_optimizer = adam(self.actor.parameters(), config.actor_lr, fused)
        self.critic_optimizer = adam(self.critic.parameters(), config.critic_lr, fused)
        self.updates = 0
        self.max_action = max_action
        self.layers = {
            name: linear_layers(net)
            for name, net in (
                ("actor", self.actor.net),
                ("q1", self.critic.q1),
                ("q2", self.critic.q2),
                ("actor_target", self.actor_target.net),
                ("q1_target", self.critic_target.q1),
                ("q2_target", self.critic_target.q2),
            )
        }
        self.compile_steps(compile_mode, hand_gradients)

    def act(self, obs: Tensor) -> Tensor:
        """The deterministic action for (B, obs) or (obs,) observations."""
        with torch.no_grad():
            return self.actor(obs)

    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One TD3 update on `batch` (`gradient_steps`); its target noise drawn here, with the
        seed's generator."""
        noise = torch.randn(
            batch.actions.shape, generator=self.generator, device=batch.actions.device
        )
        return self.gradient_steps(batch, noise)

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimizers, the update counter and the generator's state."""
        return {
            **{name: getattr(self, name).state_dict() for name in STATE_MODULES},
            "updates": self.updates,
            "generator": None if self.generator is None else self.generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore `state_dict`'s state in place: the update's layers are views of these
        parameters, so they stay bound."""
        for name in STATE_MODULES:
            getattr(self, name).load_state_dict(state[name])
        self.updates = state["updates"]
        if self.generator is not None:
            self.generator.set_state(state["generator"])


def save_actor(actor: Actor, path: str | os.PathLike[str], metadata: dict[str, Any]) -> None:
    """Save a policy others can roll out (`lwail data expert --policy x.pt`), atomically."""
    payload = {
        "kind": ACTOR_KIND,
        "obs_dim": actor.obs_dim,
        "act_dim": actor.act_dim,
        "max_action": actor.max_action,
        "hidden": list(actor.hidden),
        "metadata": metadata,
        "state_dict": actor.state_dict(),
    }
    write_with(path, lambda tmp: torch.save(payload, tmp))


def load_actor(path: str | os.PathLike[str]) -> tuple[Actor, dict[str, Any]]:
    """Load a saved actor with `weights_only=True`; returns it (eval mode) and its metadata."""
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupt or foreign file
        raise UserError(f"cannot read policy {path}: {first_line(exc)}") from None
    if not isinstance(payload, dict) or payload.get("kind") != ACTOR_KIND:
        raise UserError(f"{path} is not an lwail TD3 actor (saved by `lwail expert train`)")
    missing = [key for key in ACTOR_FIELDS if key not in payload]
    if missing:
        raise UserError(
            f"{path} is an lwail TD3 actor without {', '.join(missing)} (cut short or edited); "
            "save it again with `lwail expert train`"
        )
    obs_dim, act_dim, hidden = payload["obs_dim"], payload["act_dim"], payload["hidden"]
    sizes = [obs_dim, act_dim, *hidden] if isinstance(hidden, list | tuple) else [hidden]
    bound = payload["max_action"]
    if (
        not all(isinstance(n, int) and n > 0 for n in sizes)
        or not (isinstance(bound, int | float) and math.isfinite(bound) and bound > 0)
        or not isinstance(payload["metadata"], dict)
    ):
        raise UserError(
            f"{path}: obs_dim {obs_dim!r}, act_dim {act_dim!r}, hidden {hidden!r} and "
            f"max_action {bound!r} are not an actor's (positive integers, a positive bound)"
        )
    # checked before an actor is built: the file's sizes must not decide what is allocated
    needed = actor_shapes(obs_dim, act_dim, tuple(hidden))
    state = payload["state_dict"]
    found = (
        {key: tuple(value.shape) for key, value in state.items() if isinstance(value, Tensor)}
        if isinstance(state, dict)
        else {}
    )
    wrong = sorted(key for key in needed.keys() | found.keys() if needed.get(key) != found.get(key))
    if wrong:
        key = wrong[0]
        raise UserError(
            f"{path}: {key} is {found.get(key, 'missing')}; an actor from {obs_dim}-dim "
            f"observations through hidden {tuple(hidden)} to {act_dim}-dim actions needs "
            f"{needed.get(key, 'no such weights')}"
        )
    actor = Actor(obs_dim, act_dim, float(bound), tuple(hidden))
    actor.load_state_dict(state)
    return actor.eval(), dict(payload["metadata"])


ACTOR_FIELDS = ("obs_dim", "act_dim", "max_action", "hidden", "metadata", "state_dict")
"""What `save_actor` writes besides its kind."""


def actor_shapes(obs_dim: int, act_dim: int, hidden: tuple[int, ...]) -> dict[str, tuple[int, ...]]:
    """The weight shapes of `Actor(obs_dim, act_dim, _, hidden)`, by state-dict key."""
    dims = (obs_dim, *hidden, act_dim)
    shapes: dict[str, tuple[int, ...]] = {}
    for i, (inputs, outputs) in enumerate(itertools.pairwise(dims)):
        shapes[f"net.{2 * i}.weight"] = (outputs, inputs)
        shapes[f"net.{2 * i}.bias"] = (outputs,)
    return shapes
