"""The hand-written backward pass of `lwail.fast.backprop` against autograd, plain and stacked."""

from __future__ import annotations

from itertools import pairwise

import pytest
import torch
from torch import nn

from lwail.fast import backprop
from lwail.rl.nets import forward, linear_layers, mlp


def random_layers(
    shape: tuple[int, ...], dims: list[int], seed: int
) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(weight, bias) pairs, with a leading `shape` ((), or (K,) for stacked seeds)."""
    g = torch.Generator().manual_seed(seed)
    return [
        (
            torch.randn(*shape, out, inp, generator=g).requires_grad_(),
            torch.randn(*shape, out, generator=g).requires_grad_(),
        )
        for inp, out in pairwise(dims)
    ]


@pytest.mark.parametrize("stack", [(), (3,)])
def test_backward_gives_autograd_gradients(stack: tuple[int, ...]):
    dims = [5, 16, 16, 2]
    hand, plain = random_layers(stack, dims, 0), random_layers(stack, dims, 0)
    g = torch.Generator().manual_seed(1)
    x = torch.randn(*stack, 32, 5, generator=g)
    weight_on_output = torch.randn(*stack, 32, 2, generator=g)

    x_plain = x.clone().requires_grad_()
    out = x_plain
    for i, (w, b) in enumerate(plain):
        out = out @ w.transpose(-1, -2) + b.unsqueeze(-2)
        out = torch.relu(out) if i < len(plain) - 1 else out
    (out * weight_on_output).sum().backward()

    with torch.no_grad():
        hand_out, inputs = forward(hand, x)
        grad_x = backprop.backward(hand, inputs, weight_on_output, weights=True, to_input=True)
    torch.testing.assert_close(hand_out, out.detach())
    assert grad_x is not None and x_plain.grad is not None
    torch.testing.assert_close(grad_x, x_plain.grad)
    for (w, b), (w_ref, b_ref) in zip(hand, plain, strict=True):
        torch.testing.assert_close(w.grad, w_ref.grad)
        torch.testing.assert_close(b.grad, b_ref.grad)
    # half the hidden units are off for some inputs: the ReLU masks were exercised
    assert 0 < (inputs[1] == 0).float().mean() < 1


def test_without_weights_no_gradient_is_stored():
    layers = random_layers((), [4, 8, 1], 0)
    with torch.no_grad():
        out, inputs = forward(layers, torch.randn(6, 4))
        grad_x = backprop.backward(
            layers, inputs, torch.ones_like(out), weights=False, to_input=True
        )
    assert grad_x is not None and grad_x.shape == (6, 4)
    assert all(w.grad is None and b.grad is None for w, b in layers)


def test_only_linear_relu_nets_are_taken():
    assert len(linear_layers(mlp(4, (8, 8), 1))) == 3
    with pytest.raises(TypeError, match="Linear-ReLU"):
        linear_layers(mlp(4, (8, 8), 1, nn.GELU))
    with pytest.raises(TypeError, match="Linear-ReLU"):
        linear_layers(mlp(4, (8,), None, activate_final=True))
