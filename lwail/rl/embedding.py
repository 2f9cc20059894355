"""A state encoder phi as the RL parts use it: frozen, applied without gradients (`embed`), or
the identity where a run has no embedding (`Identity`, the `none` encoder)."""

from __future__ import annotations

import torch
from torch import Tensor, nn


class Identity(nn.Module):
    """The `none` encoder: phi(s) = s."""

    def __init__(self, obs_dim: int) -> None:
        super().__init__()
        self.dim = obs_dim

    def forward(self, obs: Tensor) -> Tensor:
        return obs


def embed(encoder: nn.Module, obs: Tensor) -> Tensor:
    """phi(obs) without gradients: the encoder is frozen downstream."""
    with torch.no_grad():
        return encoder(obs)
