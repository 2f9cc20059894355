"""The one MLP builder every network here uses (critic f, TD3 actor and critics, ICVF), and a
Linear-ReLU MLP as its `Layers`: (weight, bias) pairs as `nn.Linear` holds them, (out, in) and
(out,), or stacked over K seeds (`lwail.fast.stacked`), (K, out, in) and (K, out). TD3's update
runs its networks as layers, so that one update serves a seed and K stacked seeds."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import torch
from torch import Tensor, nn


def mlp(
    in_dim: int,
    hidden: Sequence[int],
    out_dim: int | None,
    activation: type[nn.Module] = nn.ReLU,
    activate_final: bool = False,
) -> nn.Sequential:
    """Linear-act-...-Linear. With `out_dim=None` the last hidden layer is the output.

    Layer indices follow `nn.Sequential` numbering (0, 2, ...), which is what makes the
    authors' released encoders (`net.0.*`, `net.2.*`) load into `mlp(obs, (256, 256), None, GELU,
    activate_final=True)`.
    """
    layers: list[nn.Module] = []
    dims = [in_dim, *hidden]
    for i, (a, b) in enumerate(pairwise(dims)):
        layers.append(nn.Linear(a, b))
        if i < len(hidden) - 1 or out_dim is not None or activate_final:
            layers.append(activation())
    if out_dim is not None:
        layers.append(nn.Linear(dims[-1], out_dim))
        if activate_final:
            layers.append(activation())
    return nn.Sequential(*layers)


Layers = Sequence[tuple[Tensor, Tensor]]


def linear_layers(net: nn.Sequential) -> list[tuple[Tensor, Tensor]]:
    """The (weight, bias) pairs of a Linear-ReLU-...-Linear net; any other structure is refused,
    since `forward` (and `lwail.fast.backprop.backward`) know only ReLU."""
    modules = list(net)
    linears, activations = modules[::2], modules[1::2]
    if (
        len(modules) % 2 == 0
        or not all(isinstance(m, nn.Linear) for m in linears)
        or not all(isinstance(m, nn.ReLU) for m in activations)
    ):
        raise TypeError(f"run as layers, a net must be Linear-ReLU-...-Linear, not {net}")
    return [(m.weight, m.bias) for m in linears]


def affine(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    """x W^T + b, one fused matmul: (B, in) -> (B, out), or (K, B, in) -> (K, B, out)."""
    if x.dim() == 2:
        return torch.addmm(bias, x, weight.t())
    return torch.baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))


def forward(layers: Layers, x: Tensor) -> tuple[Tensor, list[Tensor]]:
    """The net's output, and each layer's input (what `backward` needs)."""
    inputs = []
    last = len(layers) - 1
    for i, (weight, bias) in enumerate(layers):
        inputs.append(x)
        x = affine(x, weight, bias)
        if i < last:
            x = torch.relu_(x)  # a layer's backward needs its input, not its output
    return x, inputs
