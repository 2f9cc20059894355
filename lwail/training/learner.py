"""A run's TD3 learner from its config: networks seeded by the run's seed, the update compiled
where that pays, and the float32 matmul precision the run asks for."""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import torch

from lwail.config import COMPILE_MIN_UPDATES, OffPolicyConfig
from lwail.fast.backprop import HAND_GRADIENTS
from lwail.rl.td3 import TD3, CompileMode
from lwail.tasks import Task, get_task


def make_agent(config: OffPolicyConfig, hand_gradients: bool = False) -> TD3:
    """The seed's TD3, its networks drawn from torch's global generator seeded by the seed,
    and its own generator (replay sampling, target noise). `hand_gradients`: the update's
    gradients written out (`lwail.fast.backprop`, which the fast loop opts into) rather than
    autograd's."""
    task = get_task(config.task)
    device = torch.device(config.device)
    torch.manual_seed(config.seed)
    generator = torch.Generator(device=device).manual_seed(config.seed)
    return TD3(
        obs_dim=task.obs_dim,
        act_dim=task.act_dim,
        max_action=max_action(task),
        config=config.td3,
        device=device,
        generator=generator,
        compile_mode=compile_mode(config),
        hand_gradients=HAND_GRADIENTS if hand_gradients else None,
    )


def max_action(task: Task) -> float:
    """The bound of the task's actions, each in [-max_action, max_action] (the policies'
    tanh scale)."""
    env = task.make_env()
    bound = float(env.action_space.high[0])
    env.close()
    return bound


def compile_mode(config: OffPolicyConfig) -> CompileMode | None:
    """How the run's TD3 update is compiled: not at all, into fused kernels (CPU), or into
    fused kernels replayed as CUDA graphs (GPU). 'auto' compiles runs long enough to repay the
    compilation, on CPU only where the C++ compiler torch.compile builds them with is found."""
    gpu = torch.device(config.device).type == "cuda"
    if config.compile == "auto":
        updates = config.total_steps - config.learning_starts + 1
        on = updates >= COMPILE_MIN_UPDATES and (gpu or cpp_compiler() is not None)
    else:
        on = config.compile == "on"
    if not on:
        return None
    return "reduce-overhead" if gpu else "default"


def cpp_compiler() -> str | None:
    """The path of the C++ compiler torch.compile uses on CPU ($CXX, else g++; clang++ on
    macOS), or None."""
    default = "clang++" if sys.platform == "darwin" else "g++"
    return shutil.which(os.environ.get("CXX", default))


@contextmanager
def matmul_precision(precision: str) -> Iterator[None]:
    """torch's float32 matmul precision set for the block, and restored after it: the setting
    is process-wide, and one process may run several configs (tests, `lwail demo`)."""
    before = torch.get_float32_matmul_precision()
    torch.set_float32_matmul_precision(precision)
    try:
        yield
    finally:
        torch.set_float32_matmul_precision(before)
