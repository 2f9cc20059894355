"""LWAIL itself: expert pairs, frozen encoder, Wasserstein critic, TD3 (Algorithm 1)."""

from __future__ import annotations

from typing import Any

import torch

from lwail.config import LWAILConfig
from lwail.data.demos import demonstrations_for
from lwail.encoders import encoder_for
from lwail.methods import Method, register
from lwail.rewards import WassersteinReward
from lwail.runs import Run
from lwail.tasks import Task, get_task
from lwail.trainer import train_off_policy


def wasserstein_reward(
    config: Any, task: Task, learning_starts: int, cache_capacity: int | None = None
) -> WassersteinReward:
    """LWAIL's reward from a config with RunConfig's and EncoderConfig's fields and `critic`:
    expert pairs, frozen encoder, a fresh critic. Shared by LWAIL and LWAIL+PPO (Table 7), so
    the two differ only in the learner."""
    demos = demonstrations_for(config, task)
    return WassersteinReward(
        encoder=encoder_for(config, task),
        config=config.critic,
        expert_obs=demos.observations,
        expert_next_obs=demos.next_observations,
        learning_starts=learning_starts,
        device=config.device,
        generator=torch.Generator(device=config.device).manual_seed(config.seed + 1),
        cache_capacity=cache_capacity,
    )


def lwail_reward(config: LWAILConfig, run: Run) -> WassersteinReward:
    """LWAIL's reward source for one run."""
    capacity = min(config.td3.buffer_size, config.total_steps) if config.cache_embeddings else None
    return wasserstein_reward(config, get_task(config.task), config.learning_starts, capacity)


def train_lwail(config: LWAILConfig, run: Run, progress: bool = True) -> None:
    train_off_policy(config, lwail_reward(config, run), run, progress)


register(
    Method(
        "lwail",
        LWAILConfig,
        train_lwail,
        "LWAIL: ICVF embedding, Wasserstein critic, sigmoid pseudo-reward, TD3 (Algorithm 1)",
        reward=lwail_reward,
    )
)
# Table 5's embedding ablations: the same method, only the encoder differs.
for name, encoder, what in (
    ("lwail-pwdice", "pwdice", "PW-DICE's contrastive embedding, pretrained on random data"),
    ("lwail-curl", "curl", "CURL's contrastive embedding, trained online during RL"),
    ("lwail-noemb", "none", "no embedding: the critic sees raw states"),
):
    register(
        Method(
            name,
            LWAILConfig,
            train_lwail,
            f"LWAIL with {what} (Table 5)",
            {"encoder": encoder},
            reward=lwail_reward,
        )
    )
