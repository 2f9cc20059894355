"""D4RL's `*-random-v2` recipe: uniform random actions, the task-agnostic data ICVF learns from."""

from __future__ import annotations

from typing import Any

import numpy as np
from tqdm import tqdm

from lwail.data.store import (
    Episode,
    dataset_metadata,
    local_dataset_ids,
    make_episode,
    save_dataset,
)
from lwail.errors import UserError
from lwail.memory import check_fits, dataset_parts
from lwail.tasks import Task

D4RL_SIZE = 1_000_000


def random_dataset_id(task: Task, size: int = D4RL_SIZE, seed: int = 0) -> str:
    """`lwail/<task>/random-v0` for D4RL's recipe (1M steps, seed 0), else one id per variant."""
    if (size, seed) == (D4RL_SIZE, 0):
        return f"lwail/{task.name}/random-v0"
    return f"lwail/{task.name}/random-n{size}-s{seed}-v0"


def collect_random(task: Task, size: int, seed: int, progress: bool = False) -> list[Episode]:
    """`size` transitions of uniform random actions, in episodes that end on termination or
    at the task's time limit; the last episode is cut (truncated) at `size` steps. Episodes
    start where the task's `random_starts` says (maze2d: anywhere in the maze), else at its own
    start."""
    env = task.make_env()
    low, high = env.action_space.low, env.action_space.high
    rng = np.random.default_rng(seed)
    actions = rng.uniform(low, high, size=(size, len(low))).astype(env.action_space.dtype)

    def start_options() -> dict[str, Any] | None:
        return task.random_starts(rng) if task.random_starts is not None else None

    episodes: list[Episode] = []
    obs, _ = env.reset(seed=seed, options=start_options())
    observations, rewards, terminated = [obs], [], False
    start = 0
    with tqdm(total=size, desc=f"random {task.name}", unit="step", disable=not progress) as bar:
        for t in range(size):
            obs, reward, terminated, truncated, _ = env.step(actions[t])
            observations.append(obs)
            rewards.append(reward)
            if terminated or truncated or t == size - 1:
                steps = t + 1 - start
                terms = np.zeros(steps, dtype=bool)
                terms[-1] = terminated
                episodes.append(
                    make_episode(
                        observations,
                        actions[start : t + 1],
                        rewards,
                        terms,
                        ~terms & (np.arange(steps) == steps - 1),
                    )
                )
                bar.update(steps)
                start = t + 1
                if t < size - 1:
                    obs, _ = env.reset(options=start_options())  # seeded generator goes on
                    observations, rewards = [obs], []
    env.close()
    return episodes


TASK_START = "at the task's start"


def starts_of(task: Task) -> str:
    """Where the task's random episodes start, as its datasets record it."""
    return TASK_START if task.random_starts is None else "anywhere (random_starts)"


def random_dataset(task: Task, size: int = D4RL_SIZE, seed: int = 0, progress: bool = False) -> str:
    """The id of a random dataset for `task` with `size` steps from `seed`, made if missing."""
    if size < 1:
        raise UserError(f"random dataset size must be at least 1, got {size}")
    check_fits(f"a random dataset of {size} steps", dataset_parts(task, size))
    dataset_id = random_dataset_id(task, size, seed)
    if dataset_id in local_dataset_ids():
        made = dataset_metadata(dataset_id).get("lwail", {})
        # Datasets made before `starts` was recorded all started at the task's start.
        recipe = (made.get("size"), made.get("seed"), made.get("starts", TASK_START))
        if made.get("kind") == "random" and recipe == (size, seed, starts_of(task)):
            return dataset_id
        # Someone put other data under this id (an import, say): never destroy it silently.
        raise UserError(
            f"dataset {dataset_id} exists but is not {size} random steps from seed {seed}, "
            f"starting {starts_of(task)} "
            f"(it holds: {made.get('kind', 'unknown data')}); delete it to regenerate"
        )
    episodes = collect_random(task, size, seed, progress)
    returns = [ep.episode_return for ep in episodes]
    metadata = {
        "kind": "random",
        "policy": "uniform random actions",
        "size": size,
        "seed": seed,
        "starts": starts_of(task),
        "episodes": len(episodes),
        "mean_return": float(np.mean(returns)),
        "normalized_score": task.normalized_score(float(np.mean(returns))),
        "how": "D4RL random-v2 recipe: uniform actions, episodes end on termination or time limit",
    }
    save_dataset(
        dataset_id,
        episodes,
        task,
        metadata,
        algorithm_name="uniform-random",
        description=f"{size} uniform-random-action steps of {task.env_id} (D4RL random-v2 recipe)",
    )
    return dataset_id
