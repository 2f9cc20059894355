"""The Wasserstein critic f of LWAIL: its loss, gradient penalty and the pseudo-reward.

f is the Kantorovich-Rubinstein dual potential over embedded state pairs (phi(s), phi(s')).
Training pushes f low on expert pairs and high on the agent's, so the reward is sigmoid(-f).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import torch
from torch import Tensor, nn

from lwail.rl.nets import mlp

if TYPE_CHECKING:
    from lwail.fast.stacked import StackedCritics

InputForm = Literal["concat", "difference"]


class Critic(nn.Module):
    """f(x), x built from (phi(s), phi(s')) by `pair_input`; MLP [64, 64] ReLU, scalar out.

    `input_form="concat"` is the paper's concat(phi(s), phi(s')); `"difference"` is the release's
    main-run form concat(phi(s), phi(s') - phi(s)).
    """

    def __init__(
        self, embed_dim: int, hidden: tuple[int, ...] = (64, 64), input_form: InputForm = "concat"
    ) -> None:
        super().__init__()
        if input_form not in ("concat", "difference"):
            raise ValueError(f"input_form must be 'concat' or 'difference', not {input_form!r}")
        self.input_form = input_form
        self.net = mlp(2 * embed_dim, hidden, 1)

    def pair_input(self, phi_s: Tensor, phi_next: Tensor) -> Tensor:
        """(..., B, d), (..., B, d) -> (..., B, 2d)."""
        return pair_input(phi_s, phi_next, self.input_form)

    def forward(self, x: Tensor) -> Tensor:
        """(B, 2d) -> (B,)."""
        return self.net(x).squeeze(-1)


def pair_input(phi_s: Tensor, phi_next: Tensor, input_form: InputForm) -> Tensor:
    """The critic's input from embedded pairs: (..., B, d), (..., B, d) -> (..., B, 2d)."""
    second = phi_next - phi_s if input_form == "difference" else phi_next
    return torch.cat([phi_s, second], dim=-1)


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


def gradient_penalty_after_first_layer(
    weight: Tensor,
    rest: nn.Module,
    h_expert: Tensor,
    h_agent: Tensor,
    coef: float,
    generator: torch.Generator | None = None,
) -> Tensor:
    """`gradient_penalty` of f(x) = rest(W x + b), from the first layer's outputs h = W x + b.

    The layer is affine, so x_hat's outputs are u h_E + (1 - u) h_A, and
    ||grad_x f|| = ||W^T g|| = sqrt(g^T (W W^T) g), g = grad_h rest. Nothing as wide as the
    input (2 x 256 for ICVF's phi) is formed, only the layer's width (64): the critic's step
    is several times faster, and the penalty and its gradients are the plain one's to float
    rounding (tests). Draws u as `gradient_penalty` does.
    """
    u = torch.rand(h_expert.shape[0], 1, generator=generator, device=h_expert.device)
    h_hat = u * h_expert + (1.0 - u) * h_agent
    (grad_h,) = torch.autograd.grad(rest(h_hat).sum(), h_hat, create_graph=True)
    squared_norm = (grad_h * (grad_h @ (weight @ weight.T))).sum(-1)
    # a zero gradient (every unit off) gets the zero derivative that `norm` gives it
    norm = squared_norm.clamp_min(1e-30).sqrt()
    return coef * ((norm - 1.0) ** 2).mean()


def critic_loss(
    critic: Critic,
    x_expert: Tensor,
    x_agent: Tensor,
    gp_coef: float,
    generator: torch.Generator | None = None,
) -> tuple[Tensor, dict[str, Tensor]]:
    """mean(tanh f(expert)) - mean(tanh f(agent)) + GP: minimizing it lowers f on the expert.
    The penalty is taken after the first layer (`gradient_penalty_after_first_layer`).
    Returns the loss and its parts as 0-d tensors, left on the device."""
    first, rest = critic.net[0], critic.net[1:]
    h_expert, h_agent = first(x_expert), first(x_agent)
    f_expert, f_agent = rest(h_expert).squeeze(-1), rest(h_agent).squeeze(-1)
    wasserstein = torch.tanh(f_expert).mean() - torch.tanh(f_agent).mean()
    penalty = gradient_penalty_after_first_layer(
        first.weight, rest, h_expert, h_agent, gp_coef, generator
    )
    loss = wasserstein + penalty
    stats = {
        "critic/loss": loss,
        "critic/wasserstein": wasserstein,
        "critic/gradient_penalty": penalty,
        "critic/f_expert": f_expert.mean(),
        "critic/f_agent": f_agent.mean(),
    }
    return loss, {key: value.detach() for key, value in stats.items()}


def pseudo_reward(critic: Critic | StackedCritics, phi_s: Tensor, phi_next: Tensor) -> Tensor:
    """r = sigmoid(-f(phi(s), phi(s'))), in (0, 1): high where the pair looks like the expert's.

    The one definition used at collection, relabelling and evaluation. (B, d), (B, d) -> (B,);
    with stacked critics, (K, B, d), (K, B, d) -> (K, B).
    """
    return torch.sigmoid(-critic(critic.pair_input(phi_s, phi_next)))
