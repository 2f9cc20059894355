"""What LWAIL's critic sees: a state encoder phi, chosen by name or path.

`auto` is the task's ICVF phi: a committed one under `encoders/` if the project ships it, else
one cached under `.cache/encoders/`, else trained now on the task's random dataset and cached.
`none` is the identity (raw states). A path loads any saved phi, the authors' included.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch
from torch import Tensor, nn

from lwail.config import EncoderConfig
from lwail.icvf import ICVFConfig, Phi, load_encoder, save_encoder, train_icvf
from lwail.paths import PROJECT_ROOT, cache_dir
from lwail.tasks import Task

BUNDLED_ENCODERS = PROJECT_ROOT / "encoders"


class Identity(nn.Module):
    """The `none` encoder: phi(s) = s."""

    def __init__(self, obs_dim: int) -> None:
        super().__init__()
        self.dim = obs_dim

    def forward(self, obs: Tensor) -> Tensor:
        return obs


def icvf_encoder_path(task: Task, steps: int, dataset_size: int, config: ICVFConfig) -> Path:
    """Where `auto` looks: the bundled encoder first, then the cache entry for this budget."""
    bundled = BUNDLED_ENCODERS / f"{task.name}-icvf.pt"
    if bundled.is_file():
        return bundled
    tag = f"icvf-{steps}steps-{dataset_size}random-{'x'.join(map(str, config.hidden))}"
    return cache_dir() / "encoders" / task.name / f"{tag}.pt"


def train_task_encoder(
    task: Task,
    steps: int,
    dataset_size: int,
    config: ICVFConfig,
    path: Path,
    device: str = "cpu",
    seed: int = 0,
) -> Phi:
    """Train ICVF on the task's random dataset (made if missing), save phi at `path`."""
    from lwail.data.demos import transitions
    from lwail.data.random import random_dataset
    from lwail.data.store import load_episodes

    dataset_id = random_dataset(task, size=dataset_size, seed=seed)
    data = transitions(load_episodes(dataset_id, task))
    start = time.time()
    model, log = train_icvf(
        data.observations,
        data.next_observations,
        data.trajectory_ends,
        steps,
        config,
        seed=seed,
        device=device,
    )
    phi = model.phi.cpu()
    save_encoder(
        phi,
        path,
        {
            "task": task.name,
            "dataset": dataset_id,
            "steps": steps,
            "seed": seed,
            "wall_time_s": round(time.time() - start, 1),
            "final_loss": log[-1]["icvf/loss"] if log else None,
        },
    )
    return load_encoder(path, task.obs_dim)


def make_encoder(
    name: str,
    task: Task,
    *,
    icvf_steps: int,
    random_dataset_size: int,
    icvf_config: ICVFConfig,
    device: str = "cpu",
) -> nn.Module:
    """The frozen encoder `name` ('auto', 'none' or a path) for `task`, on `device`."""
    if name == "none":
        return Identity(task.obs_dim).to(device)
    if name == "auto":
        path = icvf_encoder_path(task, icvf_steps, random_dataset_size, icvf_config)
        if path.is_file():
            phi = load_encoder(path, task.obs_dim)
        else:
            print(f"no ICVF encoder for {task.name} yet: training one ({icvf_steps} steps)")
            phi = train_task_encoder(
                task, icvf_steps, random_dataset_size, icvf_config, path, device
            )
    else:
        phi = load_encoder(name, task.obs_dim)
    return phi.to(device).requires_grad_(False)


def encoder_for(config: EncoderConfig, task: Task) -> nn.Module:
    """The frozen encoder a config names, on its device."""
    return make_encoder(
        config.encoder,
        task,
        icvf_steps=config.icvf_steps,
        random_dataset_size=config.random_dataset_size,
        icvf_config=config.icvf,
        device=getattr(config, "device", "cpu"),
    )


def embed(encoder: nn.Module, obs: Tensor) -> Tensor:
    """phi(obs) without gradients: the encoder is frozen downstream."""
    with torch.no_grad():
        return encoder(obs)
