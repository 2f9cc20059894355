"""The one MLP builder every network here uses (critic f, TD3 actor and critics, ICVF)."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

from torch import nn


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
