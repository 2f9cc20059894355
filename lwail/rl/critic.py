"""The Wasserstein critic of LWAIL, LWAIL+PPO and WDAIL: one class, its loss, gradient penalty
and reward.

f is the Kantorovich-Rubinstein dual potential over pairs: embedded state pairs
(phi(s), phi(s')) for LWAIL, (s, a) or (s, s') for WDAIL. What differs between the methods is
set by the constructor, as `imitation`'s BasicRewardNet sets its inputs: the pair's form
(`InputForm`), the hidden activation, and `RewardTransform`, which says which way training
pushes f on the expert (LWAIL: low, WDAIL: high) and what reward the learner gets from f
(LWAIL: sigmoid(-f); WDAIL: exp(D) by default).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import ClassVar, Literal, Protocol, get_args

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lwail.bounds import NON_NEGATIVE, POSITIVE, FieldBounds, ScaleBudgets
from lwail.rl.nets import mlp

StatePairForm = Literal["concat", "difference"]
"""LWAIL's critic inputs from (phi(s), phi(s')): 'concat' the paper's, 'difference'
(phi(s), phi(s') - phi(s)) the release's main runs' (`CriticConfig.input_form`)."""
InputForm = Literal[StatePairForm, "state-action"]
"""What the critic sees of a transition: a state pair as above, or (s, a), WDAIL's own."""
ExpertSide = Literal["low", "high"]
"""Where training pushes f on the expert's pairs: 'low' LWAIL's f, 'high' WDAIL's D."""
RewardForm = Literal["exp", "sigmoid", "identity", "softplus"]
REWARD_FORMS: dict[str, Callable[[Tensor], Tensor]] = {
    "exp": torch.exp,
    "sigmoid": torch.sigmoid,
    "identity": lambda score: score,
    "softplus": F.softplus,  # -log(1 - sigmoid(score)), GAIL's form
}
"""The learner's reward from a critic's expert score (`RewardTransform.expert_score`)."""
PenaltyPath = Literal["first-layer", "plain"]
"""How `critic_loss` takes the gradient penalty: 'plain' by autograd through the whole input
(`gradient_penalty`, the definition), 'first-layer' its fast path
(`gradient_penalty_after_first_layer`)."""


@dataclass(frozen=True)
class RewardTransform:
    """Which way a critic's values f point, and the reward the learner gets from them.

    Training pushes the expert's f to `expert_side` (`critic_loss`); the expert score is -f where
    that side is low and f where it is high, so that it is higher for the expert either way,
    and the reward is `form` of it. LWAIL: ('low', 'sigmoid'), r = sigmoid(-f) in (0, 1).
    WDAIL: ('high', its `reward_form`), r = exp(D) by default.
    """

    expert_side: ExpertSide = "low"
    form: RewardForm = "sigmoid"

    def __post_init__(self) -> None:
        if self.expert_side not in get_args(ExpertSide):
            raise ValueError(f"expert_side must be 'low' or 'high', not {self.expert_side!r}")
        if self.form not in REWARD_FORMS:
            raise ValueError(f"form must be one of {', '.join(REWARD_FORMS)}, not {self.form!r}")

    def expert_score(self, f: Tensor) -> Tensor:
        """Critic values -> the same shape, higher for the expert (LWAIL's raw pseudo-reward)."""
        return -f if self.expert_side == "low" else f

    def __call__(self, f: Tensor) -> Tensor:
        """Critic values -> the learner's rewards, the same shape."""
        return REWARD_FORMS[self.form](self.expert_score(f))


LWAIL_REWARD = RewardTransform("low", "sigmoid")
"""LWAIL's and LWAIL+PPO's: f low on the expert, r = sigmoid(-f)."""


@dataclass(frozen=True)
class CriticConfig:
    """The Wasserstein critic f and its schedule (Table 3; docs/algorithm.md, step 2)."""

    hidden: tuple[int, ...] = (64, 64)
    lr: float = 1e-3
    gp_coef: float = 10.0
    update_every: int = 4000
    """Env steps between critic updates; each uses exactly the pairs gathered since the last."""
    update_steps: int = 40
    """Full-batch Adam steps per update (the release: 30)."""
    pretrain_steps: int = 2500
    """Full-batch steps on the first (random-action) transitions before RL starts."""
    input_form: StatePairForm = "concat"
    """'concat': (phi(s), phi(s')), the paper; 'difference': (phi(s), phi(s') - phi(s)), the
    release's main runs."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "smoke": {"update_every": 500, "pretrain_steps": 20},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(("hidden", "lr", "update_every"), POSITIVE),
        **dict.fromkeys(("gp_coef", "update_steps", "pretrain_steps"), NON_NEGATIVE),
    }


class Critic(nn.Module):
    """f(x), x built from a pair by `pair_input`; an MLP with scalar out. (..., B, D) -> (..., B).

    LWAIL: `Critic(phi_dim)`, [64, 64] ReLU on (phi(s), phi(s')), reward sigmoid(-f).
    WDAIL: `Critic(state_dim, (100, 100), "state-action", action_dim=act_dim,
    activation=nn.Tanh, reward_transform=RewardTransform("high", "exp"), symbol="d")`.
    `state_dim` is the width of what the critic sees of a state (phi(s), or the state);
    `action_dim` is needed for 'state-action' only. `symbol`, the critic's letter in its
    method's paper, names its logged values (critic/f_expert; WDAIL's critic/d_expert).
    """

    def __init__(
        self,
        state_dim: int,
        hidden: tuple[int, ...] = (64, 64),
        input_form: InputForm = "concat",
        *,
        action_dim: int | None = None,
        activation: type[nn.Module] = nn.ReLU,
        reward_transform: RewardTransform = LWAIL_REWARD,
        symbol: str = "f",
    ) -> None:
        super().__init__()
        if input_form not in get_args(InputForm):
            forms = ", ".join(repr(form) for form in get_args(InputForm))
            raise ValueError(f"input_form must be one of {forms}, not {input_form!r}")
        second_dim = state_dim
        if input_form == "state-action":
            if action_dim is None:
                raise ValueError("a 'state-action' critic needs action_dim")
            second_dim = action_dim
        self.input_form = input_form
        self.reward_transform = reward_transform
        self.symbol = symbol
        self.net = mlp(state_dim + second_dim, hidden, 1, activation=activation)

    def pair_input(self, state: Tensor, second: Tensor) -> Tensor:
        """(..., B, d), (..., B, k) -> (..., B, d + k) (`pair_input`)."""
        return pair_input(state, second, self.input_form)

    def forward(self, x: Tensor) -> Tensor:
        """(..., B, D) -> (..., B)."""
        return self.net(x).squeeze(-1)


def pair_input(state: Tensor, second: Tensor, input_form: InputForm) -> Tensor:
    """The critic's input from a pair: (..., B, d) states and (..., B, k) their next states, or
    their actions for 'state-action', -> (..., B, d + k); 'difference' takes s' - s."""
    if input_form == "difference":
        second = second - state
    return torch.cat([state, second], dim=-1)


def gradient_penalty(
    critic: nn.Module,
    x_expert: Tensor,
    x_agent: Tensor,
    coef: float,
    generator: torch.Generator | None = None,
) -> Tensor:
    """coef * mean((||grad_x f(x_hat)||_2 - 1)^2), x_hat = u x_E + (1 - u) x_pi, u ~ U(0, 1).

    One u per sample (WGAN-GP). `x_expert` and `x_agent` are (B, D) critic inputs.
    """
    u = torch.rand(x_expert.shape[0], 1, generator=generator, device=x_expert.device)
    x_hat = (u * x_expert + (1.0 - u) * x_agent).detach().requires_grad_(True)
    (grad,) = torch.autograd.grad(critic(x_hat).sum(), x_hat, create_graph=True)
    return coef * ((grad.norm(2, dim=-1) - 1.0) ** 2).mean()


def split_first_layer(net: nn.Sequential) -> tuple[nn.Linear, nn.Sequential]:
    """`net`'s first layer and the rest of it. Refused unless the first is an `nn.Linear`: the
    penalty after the first layer holds for an affine first layer only."""
    first = net[0]
    if not isinstance(first, nn.Linear):
        raise TypeError(
            "the gradient penalty after the first layer needs a net whose first module is an "
            f"nn.Linear, not {type(first).__name__}; take `gradient_penalty` on its inputs"
        )
    return first, net[1:]


def gradient_penalty_after_first_layer(
    net: nn.Sequential,
    h_expert: Tensor,
    h_agent: Tensor,
    coef: float,
    generator: torch.Generator | None = None,
) -> Tensor:
    """`gradient_penalty` of f(x) = rest(W x + b), the net `net`, from its first layer's
    outputs h = W x + b of the (B, D) inputs: `h_expert`, `h_agent` (B, width).

    The layer is affine, so x_hat's outputs are u h_E + (1 - u) h_A, and
    ||grad_x f|| = ||W^T g|| = sqrt(g^T (W W^T) g), g = grad_h rest. Nothing as wide as the
    input (2 x 256 for ICVF's phi) is formed, only the layer's width (64): the critic's step
    is several times faster, and the penalty and its gradients are the plain one's to float
    rounding (tests). Draws u as `gradient_penalty` does. A net whose first module is not an
    `nn.Linear` is refused (`split_first_layer`).
    """
    first, rest = split_first_layer(net)
    u = torch.rand(h_expert.shape[0], 1, generator=generator, device=h_expert.device)
    h_hat = u * h_expert + (1.0 - u) * h_agent
    (grad_h,) = torch.autograd.grad(rest(h_hat).sum(), h_hat, create_graph=True)
    squared_norm = (grad_h * (grad_h @ (first.weight @ first.weight.T))).sum(-1)
    # a zero gradient (every unit off) gets the zero derivative that `norm` gives it
    norm = squared_norm.clamp_min(1e-30).sqrt()
    return coef * ((norm - 1.0) ** 2).mean()


def critic_loss(
    critic: Critic,
    x_expert: Tensor,
    x_agent: Tensor,
    gp_coef: float,
    generator: torch.Generator | None = None,
    penalty: PenaltyPath = "first-layer",
) -> tuple[Tensor, dict[str, Tensor]]:
    """W + GP where training pushes the expert's f low (LWAIL), -W + GP where high (WDAIL),
    W = mean(tanh f(expert)) - mean(tanh f(agent)); `x_expert`, `x_agent`: (B, D) inputs.

    `penalty` (`PenaltyPath`): 'first-layer', the default and LWAIL's, is several times faster
    on wide inputs; WDAIL takes 'plain', as its runs were made (the two differ in the last bits).
    Returns the loss and its parts as 0-d tensors, left on the device, the critic's values
    keyed by its `symbol`."""
    take_penalty: Callable[[float, torch.Generator | None], Tensor]
    if penalty == "first-layer":
        first, rest = split_first_layer(critic.net)
        h_expert, h_agent = first(x_expert), first(x_agent)
        f_expert, f_agent = rest(h_expert).squeeze(-1), rest(h_agent).squeeze(-1)
        take_penalty = partial(gradient_penalty_after_first_layer, critic.net, h_expert, h_agent)
    elif penalty == "plain":
        f_expert, f_agent = critic(x_expert), critic(x_agent)
        take_penalty = partial(gradient_penalty, critic, x_expert, x_agent)
    else:
        raise ValueError(f"penalty must be 'first-layer' or 'plain', not {penalty!r}")
    wasserstein = torch.tanh(f_expert).mean() - torch.tanh(f_agent).mean()
    gp = take_penalty(gp_coef, generator)
    low = critic.reward_transform.expert_side == "low"
    loss = (wasserstein if low else -wasserstein) + gp
    stats = {
        "critic/loss": loss,
        "critic/wasserstein": wasserstein,
        "critic/gradient_penalty": gp,
        f"critic/{critic.symbol}_expert": f_expert.mean(),
        f"critic/{critic.symbol}_agent": f_agent.mean(),
    }
    return loss, {key: value.detach() for key, value in stats.items()}


class PairCritic(Protocol):
    """What `pseudo_reward` needs of a critic: `Critic`, or K of them stacked
    (`lwail.fast.stacked.StackedCritics`)."""

    reward_transform: RewardTransform

    def pair_input(self, state: Tensor, second: Tensor) -> Tensor: ...

    def __call__(self, x: Tensor) -> Tensor: ...


def pseudo_reward(critic: PairCritic, state: Tensor, second: Tensor) -> Tensor:
    """The learner's reward of pairs: the critic's `reward_transform` of f(pair). LWAIL's
    r = sigmoid(-f(phi(s), phi(s'))), in (0, 1), is high where the pair looks like the expert's.

    The one definition used at collection, relabelling and evaluation. (B, d), (B, k) -> (B,);
    with stacked critics, (K, B, d), (K, B, k) -> (K, B).
    """
    return critic.reward_transform(critic(critic.pair_input(state, second)))
