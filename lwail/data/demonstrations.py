"""From stored episodes to what a run learns from: expert pairs and flat transitions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lwail.data.store import Episode, load_episodes, local_dataset_ids
from lwail.errors import UserError
from lwail.tasks import Task

if TYPE_CHECKING:
    from lwail.config import RunConfig

RELEASE_POOL = 10
"""The release takes its one expert episode as the best of the dataset's first 10."""


def select_trajectories(
    episodes: Sequence[Episode], k: int | str | None, pool: int | None = None
) -> list[Episode]:
    """The expert episodes a run imitates.

    With no `pool` (the default):
    k = 1: the release's rule, the highest-return episode among the first 10.
    k > 1: the first k episodes (no rule is published for several; taking them in order keeps
    the choice independent of returns, so the set is an unbiased sample of the expert).
    k = None or "all": every episode.
    With a `pool` P: the k highest-return episodes among the first P, in dataset order (the
    release's Table 6 set: the best 10 of the first 50, docs/algorithm.md).
    """
    if k is None or k == "all":
        return list(episodes)
    if not isinstance(k, int) or k < 1:
        raise UserError(f"number of trajectories must be a positive integer or 'all', got {k!r}")
    if pool is not None and not k <= pool <= len(episodes):
        raise UserError(
            f"trajectory_pool {pool} must be between the {k} trajectories and the dataset's "
            f"{len(episodes)} episodes"
        )
    if k > len(episodes):
        raise UserError(f"{k} trajectories requested, the dataset has {len(episodes)}")
    if pool is None and k > 1:
        return list(episodes[:k])
    candidates = list(episodes[: RELEASE_POOL if pool is None else pool])
    best = sorted(candidates, key=lambda ep: ep.episode_return, reverse=True)[:k]
    return [ep for ep in candidates if any(ep is b for b in best)]


def subsample(episode: Episode, factor: int, rng: np.random.Generator) -> np.ndarray:
    """Indices t of the kept steps (pairs s_t -> s_t+1): one out of every `factor`, from a random
    offset in [0, factor) (Table 6 uses 10). factor 1 keeps every step."""
    if factor < 1:
        raise UserError(f"subsampling factor must be at least 1, got {factor}")
    if factor > len(episode):  # the random offset could fall past its end: no pair, or one
        raise UserError(
            f"subsample {factor} is longer than a {len(episode)}-step expert trajectory, whose "
            f"pairs it would drop; use at most {len(episode)}"
        )
    offset = int(rng.integers(factor)) if factor > 1 else 0
    return np.arange(offset, len(episode), factor)


@dataclass(frozen=True)
class Demonstrations:
    """Expert pairs, float32: (s, s') for state-only learners, (s, a) for those with actions."""

    observations: np.ndarray
    """(N, obs_dim)."""
    next_observations: np.ndarray
    """(N, obs_dim)."""
    actions: np.ndarray
    """(N, act_dim)."""

    @property
    def num_pairs(self) -> int:
        return len(self.observations)


def make_demonstrations(
    episodes: Sequence[Episode],
    num_trajectories: int | str | None = 1,
    subsample_factor: int = 1,
    seed: int = 0,
    pool: int | None = None,
) -> Demonstrations:
    """Select trajectories, subsample each (its own random offset), stack the pairs."""
    rng = np.random.default_rng(seed)
    obs, next_obs, actions = [], [], []
    for ep in select_trajectories(episodes, num_trajectories, pool):
        t = subsample(ep, subsample_factor, rng)
        obs.append(ep.observations[t])
        next_obs.append(ep.observations[t + 1])
        actions.append(ep.actions[t])
    return Demonstrations(
        observations=np.concatenate(obs).astype(np.float32),
        next_observations=np.concatenate(next_obs).astype(np.float32),
        actions=np.concatenate(actions).astype(np.float32),
    )


@dataclass(frozen=True)
class Transitions:
    """All steps of a dataset, flat and float32 (bool flags), e.g. for ICVF's goal sampling."""

    observations: np.ndarray
    """(N, obs_dim)."""
    next_observations: np.ndarray
    """(N, obs_dim)."""
    actions: np.ndarray
    """(N, act_dim)."""
    terminals: np.ndarray
    """(N,) bool: s' is terminal."""
    trajectory_ends: np.ndarray
    """(N,) bool: the last step of its trajectory (terminal, time limit or end of the data)."""

    def __len__(self) -> int:
        return len(self.observations)


def transitions(episodes: Sequence[Episode]) -> Transitions:
    """Concatenate episodes step by step; trajectory ends come from the episode boundaries."""
    if not episodes:
        raise UserError("no episodes to make transitions from")
    ends = []
    for ep in episodes:
        end = np.zeros(len(ep), dtype=bool)
        end[-1] = True
        ends.append(end)
    return Transitions(
        observations=np.concatenate([ep.observations[:-1] for ep in episodes]).astype(np.float32),
        next_observations=np.concatenate([ep.observations[1:] for ep in episodes]).astype(
            np.float32
        ),
        actions=np.concatenate([ep.actions for ep in episodes]).astype(np.float32),
        terminals=np.concatenate([ep.terminations for ep in episodes]),
        trajectory_ends=np.concatenate(ends),
    )


def expert_dataset_id(task: Task, requested: str | None = None) -> str:
    """The expert dataset a run uses: `requested`; else the project's local
    `lwail/<task>/expert-v0` if it exists; else the task's Minari id (downloaded if possible)."""
    if requested:
        return requested
    local = f"lwail/{task.name}/expert-v0"
    if local in local_dataset_ids() or task.minari_expert_id is None:
        return local
    return task.minari_expert_id


def expert_demonstrations(
    task: Task,
    dataset_id: str | None = None,
    num_trajectories: int | None = 1,
    subsample: int = 1,
    seed: int = 0,
    pool: int | None = None,
) -> Demonstrations:
    """Load the task's expert dataset and cut the demonstrations a run learns from."""
    episodes = load_episodes(expert_dataset_id(task, dataset_id), task)
    return make_demonstrations(episodes, num_trajectories, subsample, seed, pool)


def demonstrations_for(config: RunConfig, task: Task) -> Demonstrations:
    """The demonstrations a run's config asks for (dataset, trajectories, subsampling, seed)."""
    return expert_demonstrations(
        task,
        dataset_id=config.expert_dataset,
        num_trajectories=config.num_trajectories,
        subsample=config.subsample,
        seed=config.seed,
        pool=config.trajectory_pool,
    )


def expert_provenance(config: RunConfig, task: Task) -> dict[str, Any]:
    """What a run records of its demonstrations: the dataset, and the D4RL-normalized score of
    the trajectories it imitates (the ceiling of its own score)."""
    dataset_id = expert_dataset_id(task, config.expert_dataset)
    episodes = load_episodes(dataset_id, task)
    chosen = select_trajectories(episodes, config.num_trajectories, config.trajectory_pool)
    expert_return = float(np.mean([ep.episode_return for ep in chosen]))
    return {
        "expert_dataset_id": dataset_id,
        "expert_return": expert_return,
        "expert_score": task.normalized_score(expert_return),
    }
