"""The two contrastive embeddings of Table 5, as LWAIL encoders: PW-DICE's and CURL's.

Both learn with InfoNCE (Oord et al. 2018). PW-DICE (Yan et al. 2024) pretrains before RL on
the random data, with consecutive states (s, s') as positives; CURL (Laskin et al. 2020) trains
during RL as an auxiliary loss, with noisy copies of a state as positives, a bilinear score and
a momentum key encoder. The authors' release attaches CURL's loss to parameters no optimizer
steps and overwrites the PW-DICE encoder it loads; here both really train and are really used.
"""

from __future__ import annotations

import copy
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn
from tqdm import tqdm

from lwail.bounds import DISCOUNT, NON_NEGATIVE, POSITIVE, FieldBounds, ScaleBudgets
from lwail.errors import UserError, first_line
from lwail.io import write_with
from lwail.rl.icvf import Phi
from lwail.rl.nets import mlp

PWDICE_KIND = "lwail-pwdice-encoder"


def info_nce(logits: Tensor) -> tuple[Tensor, Tensor]:
    """Cross-entropy of (B, B) scores whose positives are on the diagonal; and the accuracy
    of picking each row's positive among the B candidates (chance: 1 / B)."""
    labels = torch.arange(logits.shape[0], device=logits.device)
    loss = F.cross_entropy(logits, labels)
    accuracy = (logits.argmax(dim=1) == labels).float().mean()
    return loss, accuracy


@dataclass(frozen=True)
class PWDICEConfig:
    """PW-DICE's embedding (Yan et al. 2024): S -> 128 -> 128 -> 32, L2-normalized."""

    hidden: tuple[int, ...] = (128, 128)
    dim: int = 32
    batch_size: int = 4096
    lr: float = 1e-3
    grad_clip: float = 1.0
    epochs: int = 200
    temperature: float = 0.1
    """Scale of the cosine scores. PW-DICE's paper gives none; 0.1 is SimCLR's usual value: on unit
    vectors, scores in [-1, 1] alone cannot separate one positive from 4095 negatives."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "quick": {"epochs": 20},
        "demo": {"epochs": 1},
        "smoke": {"epochs": 1},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = dict.fromkeys(
        ("hidden", "dim", "batch_size", "lr", "grad_clip", "epochs", "temperature"), POSITIVE
    )


class ContrastiveEncoder(nn.Module):
    """phi(s) = normalize(MLP(s)): (B, obs) -> (B, dim) unit vectors."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], dim: int) -> None:
        super().__init__()
        self.obs_dim, self.hidden, self.dim = obs_dim, tuple(hidden), dim
        self.net = mlp(obs_dim, hidden, dim)

    def forward(self, obs: Tensor) -> Tensor:
        return F.normalize(self.net(obs), dim=-1)


def pwdice_loss(
    encoder: ContrastiveEncoder, obs: Tensor, next_obs: Tensor, temperature: float
) -> tuple[Tensor, Tensor]:
    """InfoNCE of phi(s) . phi(s') / T: each s' against the batch's other next states."""
    return info_nce(encoder(obs) @ encoder(next_obs).T / temperature)


def train_pwdice(
    observations: np.ndarray,
    next_observations: np.ndarray,
    config: PWDICEConfig,
    seed: int = 0,
    device: str = "cpu",
    progress: bool = True,
    checkpoint: Path | None = None,
) -> tuple[ContrastiveEncoder, list[dict[str, float]]]:
    """Pretrain PW-DICE's encoder for `config.epochs` passes over the (s, s') pairs.

    With `checkpoint`, the state after each epoch is written there and a stopped pretraining
    resumes from it (an epoch on 1M pairs takes minutes on a CPU); the caller removes it."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        encoder = ContrastiveEncoder(observations.shape[1], config.hidden, config.dim).to(device)
    generator = torch.Generator(device=device).manual_seed(seed)
    optimizer = torch.optim.Adam(encoder.parameters(), lr=config.lr)
    log: list[dict[str, float]] = []
    # What the checkpoint must match to be resumed: the same config, data and seed.
    identity = {"config": asdict(config), "pairs": len(observations), "seed": seed}
    if checkpoint is not None and checkpoint.is_file():
        state = torch.load(checkpoint, map_location=device, weights_only=True)
        if state["identity"] == identity:
            encoder.load_state_dict(state["encoder"])
            optimizer.load_state_dict(state["optimizer"])
            generator.set_state(state["generator"])
            log = state["log"]
            print(f"resuming PW-DICE pretraining after epoch {len(log)} from {checkpoint}")
    obs = torch.as_tensor(observations, dtype=torch.float32, device=device)
    next_obs = torch.as_tensor(next_observations, dtype=torch.float32, device=device)
    batch = min(config.batch_size, len(obs))
    epochs = range(len(log) + 1, config.epochs + 1)
    earlier_s, start_time = (log[-1]["wall_time_s"] if log else 0.0), time.time()
    for epoch in tqdm(epochs, desc="pwdice", initial=len(log), total=config.epochs,
                      disable=not progress):  # fmt: skip
        order = torch.randperm(len(obs), generator=generator, device=device)
        losses, accuracies = [], []
        for start in range(0, len(obs) - batch + 1, batch):
            index = order[start : start + batch]
            loss, accuracy = pwdice_loss(encoder, obs[index], next_obs[index], config.temperature)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(encoder.parameters(), config.grad_clip)
            optimizer.step()
            losses.append(loss.item())
            accuracies.append(accuracy.item())
        log.append(
            {
                "epoch": epoch,
                "pwdice/loss": float(np.mean(losses)),
                "pwdice/accuracy": float(np.mean(accuracies)),
                "wall_time_s": round(earlier_s + time.time() - start_time, 1),
            }
        )
        if checkpoint is not None:
            state = {
                "identity": identity,
                "encoder": encoder.state_dict(),
                "optimizer": optimizer.state_dict(),
                "generator": generator.get_state(),
                "log": log,
            }
            write_with(checkpoint, lambda tmp, state=state: torch.save(state, tmp))
    return encoder.requires_grad_(False).eval(), log


def save_pwdice(
    encoder: ContrastiveEncoder, path: str | os.PathLike[str], metadata: dict[str, Any]
) -> None:
    payload = {
        "kind": PWDICE_KIND,
        "obs_dim": encoder.obs_dim,
        "hidden": list(encoder.hidden),
        "dim": encoder.dim,
        "metadata": metadata,
        "state_dict": encoder.state_dict(),
    }
    write_with(path, lambda tmp: torch.save(payload, tmp))


def load_pwdice(path: str | os.PathLike[str], obs_dim: int) -> ContrastiveEncoder:
    """A saved PW-DICE encoder (weights only), frozen; refused if its input is not obs_dim."""
    try:
        payload = torch.load(Path(path), map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupt or foreign file
        raise UserError(f"cannot read PW-DICE encoder {path}: {first_line(exc)}") from None
    if not isinstance(payload, dict) or payload.get("kind") != PWDICE_KIND:
        raise UserError(f"{path} is not a PW-DICE encoder")
    if payload["obs_dim"] != obs_dim:
        raise UserError(
            f"PW-DICE encoder {path} takes {payload['obs_dim']}-dim observations, "
            f"the task has {obs_dim}"
        )
    encoder = ContrastiveEncoder(obs_dim, tuple(payload["hidden"]), payload["dim"])
    encoder.load_state_dict(payload["state_dict"])
    return encoder.requires_grad_(False).eval()


@dataclass(frozen=True)
class CURLConfig:
    """CURL for states (Laskin et al. 2020's encoder settings)."""

    hidden: tuple[int, ...] = (256, 256)
    """phi's shape, as ICVF's, so that the critic sees an embedding of the same size."""
    noise_std: float = 0.1
    """Positives are two N(0, 0.1)-noisy copies of the same state."""
    lr: float = 1e-3
    batch_size: int = 256
    key_tau: float = 0.05
    """EMA rate of the momentum key encoder (CURL's encoder_tau)."""

    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(("hidden", "lr", "batch_size"), POSITIVE),
        "noise_std": NON_NEGATIVE,
        "key_tau": DISCOUNT,
    }


class CURLEncoder(nn.Module):
    """phi trained online: `auxiliary_update(obs)` takes one InfoNCE step on a replay batch.

    score(q, k) = q^T W k with q = phi(s + eps), k = phi_key(s + eps'), phi_key an EMA of phi.
    """

    def __init__(self, obs_dim: int, config: CURLConfig) -> None:
        super().__init__()
        self.config = config
        self.batch_size = config.batch_size
        self.phi = Phi(obs_dim, config.hidden)
        self.dim = self.phi.dim
        self.key = copy.deepcopy(self.phi).requires_grad_(False)
        self.bilinear = nn.Parameter(torch.eye(self.dim) * 0.01)
        self.optimizer = torch.optim.Adam([*self.phi.parameters(), self.bilinear], lr=config.lr)
        self.initial = [p.detach().clone() for p in self.phi.parameters()]

    def forward(self, obs: Tensor) -> Tensor:
        return self.phi(obs)

    def training_state(self) -> dict[str, Any]:
        """phi, its key encoder, the bilinear map, their optimizer and phi's initial weights
        (which `curl/weight_change` measures from), for checkpoints."""
        return {
            "weights": self.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "initial": [p.clone() for p in self.initial],
        }

    def load_training_state(self, state: dict[str, Any]) -> None:
        self.load_state_dict(state["weights"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.initial = [p.clone() for p in state["initial"]]

    def curl_loss(self, obs: Tensor, generator: torch.Generator) -> tuple[Tensor, Tensor]:
        std = self.config.noise_std

        def noisy() -> Tensor:
            return obs + std * torch.randn(obs.shape, generator=generator, device=obs.device)

        query = self.phi(noisy())
        with torch.no_grad():
            key = self.key(noisy())
        logits = query @ self.bilinear @ key.T
        return info_nce(logits - logits.max(dim=1, keepdim=True).values.detach())

    def auxiliary_update(self, obs: Tensor, generator: torch.Generator) -> dict[str, float]:
        loss, accuracy = self.curl_loss(obs, generator)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        with torch.no_grad():
            torch._foreach_lerp_(
                list(self.key.parameters()), list(self.phi.parameters()), self.config.key_tau
            )
            moved = sum(
                (p - p0).pow(2).sum()
                for p, p0 in zip(self.phi.parameters(), self.initial, strict=True)
            )
        return {
            "curl/loss": loss.item(),
            "curl/accuracy": accuracy.item(),
            "curl/weight_change": float(moved.sqrt()),
        }
