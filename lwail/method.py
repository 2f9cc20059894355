"""LWAIL itself: expert pairs, frozen encoder, Wasserstein critic, TD3 (Algorithm 1)."""

from __future__ import annotations

import torch

from lwail.config import LWAILConfig
from lwail.data.demos import expert_demonstrations
from lwail.encoders import make_encoder
from lwail.methods import Method, register
from lwail.rewards import WassersteinReward
from lwail.runs import Run
from lwail.tasks import get_task
from lwail.trainer import train_off_policy


def train_lwail(config: LWAILConfig, run: Run, progress: bool = True) -> None:
    task = get_task(config.task)
    demos = expert_demonstrations(
        task,
        dataset_id=config.expert_dataset,
        num_trajectories=config.num_trajectories,
        subsample=config.subsample,
        seed=config.seed,
    )
    encoder = make_encoder(
        config.encoder,
        task,
        icvf_steps=config.icvf_steps,
        random_dataset_size=config.random_dataset_size,
        icvf_config=config.icvf,
        device=config.device,
    )
    reward = WassersteinReward(
        encoder=encoder,
        config=config.critic,
        expert_obs=demos.observations,
        expert_next_obs=demos.next_observations,
        learning_starts=config.learning_starts,
        device=config.device,
        generator=torch.Generator(device=config.device).manual_seed(config.seed + 1),
    )
    train_off_policy(config, reward, run, progress)


register(
    Method(
        "lwail",
        LWAILConfig,
        train_lwail,
        "LWAIL: ICVF embedding, Wasserstein critic, sigmoid pseudo-reward, TD3 (Algorithm 1)",
    )
)
