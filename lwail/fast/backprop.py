"""TD3's gradients written out for its ReLU MLPs: the fast loop's (`HAND_GRADIENTS`, which a
`lwail.rl.td3.TD3` opts into), beside autograd's of its losses, which define them.

Why by hand: on CPU a TD3 update of 256-wide networks is a dozen matmuls near the core's float32
peak, and autograd's work around them (graph nodes, gradient accumulation, a fresh buffer per
intermediate) is a large part of the rest. Written out, the backward pass is the same matmuls
and ReLU masks and gives the same numbers to float rounding (tests compare them with
autograd's), with less around them: the update is 1.09x autograd's (`bench/kernels.py`, its
"TD3 update" line). Being tensor code without autograd, each gradient function compiles to one
graph (`compile_mode`): on a GPU, one CUDA-graph replay.

A network is its `Layers` (`lwail.rl.nets`): (weight, bias) pairs, plain or stacked over K
seeds, with ReLU between layers, run by `forward`. Every function takes either form; the batch
is the second-to-last dim, so a loss is 0-d, or (K,) for stacked seeds.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from lwail.rl.nets import Layers, forward
from lwail.rl.td3 import Batch, TD3Update


def backward(
    layers: Layers, inputs: Sequence[Tensor], grad: Tensor, *, weights: bool, to_input: bool
) -> Tensor | None:
    """Backpropagate d loss / d output through the net `forward` ran. With `weights`, every
    layer's weight and bias gradient is stored in its `.grad` (replacing what was there); with
    `to_input`, d loss / d input is returned."""
    for i in reversed(range(len(layers))):
        weight, bias = layers[i]
        if weights:
            weight.grad = grad.transpose(-1, -2) @ inputs[i]
            bias.grad = grad.sum(-2)
        if i == 0 and not to_input:
            return None
        grad = grad @ weight
        if i > 0:  # through the ReLU whose output is this layer's input
            grad = torch.ops.aten.threshold_backward(grad, inputs[i], 0.0)
    return grad


@torch.no_grad()
def critic_gradients(q1: Layers, q2: Layers, x: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
    """TD3's critic loss, mean (Q1 - y)^2 + mean (Q2 - y)^2 on inputs x = concat(s, a) against
    the target y, with both critics' gradients stored; returns it and Q1's mean (a stat)."""
    losses, means = [], []
    for layers in (q1, q2):
        q, inputs = forward(layers, x)
        error = q.squeeze(-1) - target
        losses.append(error.square().mean(-1))
        means.append(q.squeeze(-1).mean(-1))
        grad = (error * (2.0 / error.shape[-1])).unsqueeze(-1)
        backward(layers, inputs, grad, weights=True, to_input=False)
    return losses[0] + losses[1], means[0]


@torch.no_grad()
def actor_gradients(actor: Layers, q1: Layers, obs: Tensor, max_action: float) -> Tensor:
    """TD3's actor loss, -mean Q1(s, pi(s)) with pi(s) = max_action tanh(actor(s)), with the
    actor's gradients stored (the critic is fixed in this step: its `.grad` is not touched)."""
    pre_tanh, actor_inputs = forward(actor, obs)
    squashed = torch.tanh(pre_tanh)
    q, q_inputs = forward(q1, torch.cat([obs, max_action * squashed], -1))
    grad_q = torch.full_like(q, -1.0 / q.shape[-2])
    grad_x = backward(q1, q_inputs, grad_q, weights=False, to_input=True)
    assert grad_x is not None
    grad_action = grad_x[..., obs.shape[-1] :]
    grad_pre_tanh = grad_action * (max_action * (1.0 - squashed * squashed))
    backward(actor, actor_inputs, grad_pre_tanh, weights=True, to_input=False)
    return -q.squeeze(-1).mean(-1)


class HandGradients:
    """`lwail.rl.td3.HandGradients` by the functions above: TD3's update with its gradients
    written out. A `TD3` built with `hand_gradients=HAND_GRADIENTS` runs it."""

    def critic(self, update: TD3Update, batch: Batch, noise: Tensor) -> tuple[Tensor, Tensor]:
        """`critic_loss`'s gradients, into the critics' `.grad`; its losses and Q1's mean."""
        x = torch.cat([batch.obs, batch.actions], -1)
        target = update.target(batch, noise)
        return critic_gradients(update.layers["q1"], update.layers["q2"], x, target)

    def actor(self, update: TD3Update, obs: Tensor) -> Tensor:
        """`actor_loss`'s gradients, into the actor's `.grad`; its loss."""
        return actor_gradients(update.layers["actor"], update.layers["q1"], obs, update.max_action)


HAND_GRADIENTS = HandGradients()
