"""Shared fixtures: a private data and cache folder per test session, a tiny expert set, and
every method's smoke run on it.

Nothing here reads ../shared: the "expert" of the smoke tests is a fixed linear policy on the
real Hopper-v5, recorded into a real Minari dataset. It is no expert; smoke runs only check that
every phase of a method runs and writes what it should.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="session", autouse=True)
def private_data_home(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Point Minari and the lwail cache at a session folder, so tests never touch the user's."""
    from lwail.paths import data_home

    home = tmp_path_factory.mktemp("lwail-home")
    with data_home(home):
        yield home


def record_linear_policy(task_name: str, dataset_id: str, episodes: int = 3) -> str:
    """Record a fixed linear policy's episodes on a real env as a Minari dataset."""
    from lwail.data.store import local_dataset_ids, make_episode, save_dataset
    from lwail.tasks import get_task

    if dataset_id in local_dataset_ids():
        return dataset_id
    task = get_task(task_name)
    env = task.make_env()
    weights = np.random.default_rng(0).normal(0, 0.3, (task.act_dim, task.obs_dim))
    recorded = []
    for i in range(episodes):
        obs, _ = env.reset(seed=i)
        observations, actions, rewards = [obs], [], []
        done = terminated = False
        while not done:
            action = np.clip(weights @ obs, -1, 1).astype(np.float32)
            obs, reward, terminated, truncated, _ = env.step(action)
            observations.append(obs)
            actions.append(action)
            rewards.append(reward)
            done = terminated or truncated or len(actions) >= 200
        last = np.arange(len(actions)) == len(actions) - 1
        recorded.append(
            make_episode(observations, actions, rewards, last & terminated, last & ~terminated)
        )
    save_dataset(
        dataset_id,
        recorded,
        task,
        {"policy": "fixed linear (tests)", "episodes": episodes},
        algorithm_name="linear-test-policy",
        description="test fixture, not an expert",
    )
    return dataset_id


@pytest.fixture(scope="session")
def hopper_expert(private_data_home: Path) -> str:
    return record_linear_policy("hopper", "lwail/hopper/expert-v0")


@pytest.fixture(scope="session", autouse=True)
def one_thread() -> None:
    """One torch thread: results then do not depend on the machine's core count, and two test
    processes on a 2-core machine do not oversubscribe it."""
    import torch

    torch.set_num_threads(1)


@pytest.fixture(scope="session", autouse=True)
def no_bundled_encoders(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """`auto` trains its own smoke-budget ICVF in the session cache, as on a checkout without
    `encoders/`: the smoke tests' numbers then do not hang on the committed weights. The bundled
    encoders and `auto`'s choice of them are tested directly (tests/test_icvf.py). Session-wide,
    so that module fixtures (made before function ones) see it too."""
    import lwail.training.encoders

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(
            lwail.training.encoders, "BUNDLED_ENCODERS", tmp_path_factory.mktemp("no-bundled")
        )
        yield


@pytest.fixture(scope="session")
def smoke_run(
    tmp_path_factory: pytest.TempPathFactory, hopper_expert: str
) -> Callable[[str], Path]:
    """`smoke_run(name)`: the folder of method `name`'s smoke run on Hopper
    (`helpers.smoke_config`), trained on first use and shared by the tests that read it:
    tests/test_smoke.py checks what every method's run writes, the method's own test module
    what only its run does. Tests read the folder; none may change it."""
    from helpers import smoke_config

    from lwail.experiments.registry import get_method
    from lwail.methods import run_method

    root = tmp_path_factory.mktemp("smoke")
    done: dict[str, Path] = {}

    def run(name: str) -> Path:
        if name not in done:
            method = get_method(name)
            done[name] = run_method(method, smoke_config(name), root / name, progress=False)
        return done[name]

    return run
