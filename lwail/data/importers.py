"""Import D4RL-style flat transition files (hdf5 or npz) as Minari datasets.

A file holds aligned arrays `observations`, `actions`, `next_observations`, `rewards`,
`terminals` and optionally `timeouts` (D4RL's older files lack it). Episodes end at a terminal,
a timeout, or wherever `next_observations[t]` differs from `observations[t + 1]` (a reset).
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import h5py
import numpy as np

from lwail.data.store import Episode, make_episode, save_dataset
from lwail.errors import UserError, first_line
from lwail.tasks import Task

REQUIRED = ("observations", "actions", "next_observations", "rewards", "terminals")
OPTIONAL = ("timeouts",)
PER_STEP = ("rewards", "terminals", "timeouts")
"""The arrays holding one value per transition: shape (N,)."""
ACTION_TOLERANCE = 1e-3
"""How far, as a fraction of an action dimension's range, an imported action may lie outside
the task's action space (float rounding); beyond it the file was recorded for other bounds."""


def read_arrays(path: Path) -> dict[str, np.ndarray]:
    """The required and optional arrays of an .hdf5/.h5 or .npz file; other entries are ignored."""
    if not path.is_file():
        raise UserError(f"{path} does not exist")
    wanted = REQUIRED + OPTIONAL
    try:
        if path.suffix in (".hdf5", ".h5"):
            with h5py.File(path, "r") as f:
                arrays = {
                    k: np.asarray(f[k][()]) for k in wanted if isinstance(f.get(k), h5py.Dataset)
                }
        elif path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as f:  # no pickles: loading must not run code
                arrays = {k: np.asarray(f[k]) for k in wanted if k in f.files}
        else:
            raise UserError(
                f"{path}: unknown file type {path.suffix!r}; expected .hdf5, .h5 or .npz"
            )
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:  # cut short, or foreign
        raise UserError(f"{path} cannot be read: {first_line(e)}") from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise UserError(f"{path} lacks {', '.join(missing)} (needs {', '.join(REQUIRED)})")
    return arrays


def split_episodes(arrays: dict[str, np.ndarray], task: Task, source: str) -> list[Episode]:
    """Cut flat transitions into episodes; sizes are checked against `task` first."""
    obs, next_obs = arrays["observations"], arrays["next_observations"]
    n = len(obs)
    if n == 0:
        raise UserError(f"{source}: no transitions (empty trajectory)")
    for key, dim in (
        ("observations", task.obs_dim),
        ("next_observations", task.obs_dim),
        ("actions", task.act_dim),
    ):
        shape = arrays[key].shape
        if len(shape) != 2 or shape[1] != dim:
            raise UserError(
                f"{source}: {key} have shape {shape}, task {task.name} needs (N, {dim})"
            )
    for key in REQUIRED + OPTIONAL:
        if key in arrays and len(arrays[key]) != n:
            raise UserError(f"{source}: {key} has {len(arrays[key])} rows, observations {n}")
    for key in PER_STEP:
        if key in arrays and arrays[key].ndim != 1:
            raise UserError(
                f"{source}: {key} have shape {arrays[key].shape}, expected ({n},): one per "
                "transition"
            )
    for key, values in arrays.items():
        bad = ~np.isfinite(values.astype(np.float64))
        if bad.any():
            raise UserError(f"{source}: {int(bad.sum())} NaN/inf values in {key}")
    check_actions(arrays["actions"], task, source)
    terminals = arrays["terminals"].astype(bool)
    timeouts = arrays.get("timeouts", np.zeros(n)).astype(bool)
    jumps = np.zeros(n, dtype=bool)
    jumps[:-1] = np.any(next_obs[:-1] != obs[1:], axis=1)
    ends = terminals | timeouts | jumps
    ends[-1] = True
    episodes = []
    start = 0
    for end in np.flatnonzero(ends):
        sl = slice(start, end + 1)
        steps = end + 1 - start
        last = np.arange(steps) == steps - 1
        episodes.append(
            make_episode(
                np.concatenate([obs[sl], next_obs[end : end + 1]]),
                arrays["actions"][sl],
                arrays["rewards"][sl],
                terminals[sl] & last,  # a terminal mid-episode cannot be: it ends the episode
                last & ~terminals[end],
            )
        )
        start = end + 1
    return episodes


def check_actions(actions: np.ndarray, task: Task, source: str) -> None:
    """Refuse actions outside the task's action space by more than ACTION_TOLERANCE of its
    range: data recorded for other bounds (or another task) would teach the wrong actions."""
    env = task.make_env()
    low, high = env.action_space.low, env.action_space.high
    env.close()
    slack = ACTION_TOLERANCE * (high - low)
    outside = (actions < low - slack) | (actions > high + slack)
    if outside.any():
        excess = float(np.max(np.maximum(low - actions, actions - high)))
        raise UserError(
            f"{source}: {int(outside.any(axis=1).sum())} actions lie outside the {task.name} "
            f"action space [{low.min():g}, {high.max():g}] (by up to {excess:.3g}); "
            "import data recorded for this task's bounds"
        )


def default_import_id(task: Task, path: Path) -> str:
    """`lwail/<task>/<file stem>-v0`, the stem reduced to the characters Minari ids allow."""
    name = re.sub(r"[^-\w]+", "-", path.stem).strip("-") or "imported"
    return f"lwail/{task.name}/{name}-v0"


def import_file(
    task: Task, path: str | Path, dataset_id: str | None = None, *, overwrite: bool = False
) -> tuple[str, list[Episode]]:
    """Import a transition file as a dataset for `task`; returns (dataset id, episodes)."""
    path = Path(path)
    episodes = split_episodes(read_arrays(path), task, str(path))
    dataset_id = dataset_id or default_import_id(task, path)
    returns = [ep.episode_return for ep in episodes]
    metadata = {
        "kind": "import",
        "source": str(path.resolve()),
        "episodes": len(episodes),
        "steps": int(sum(len(ep) for ep in episodes)),
        "mean_return": float(np.mean(returns)),
        "normalized_score": task.normalized_score(float(np.mean(returns))),
        "how": "flat transitions split at terminals, timeouts and next_obs/obs discontinuities",
    }
    save_dataset(
        dataset_id,
        episodes,
        task,
        metadata,
        algorithm_name="imported",
        description=f"imported from {path.name} for {task.env_id}",
        overwrite=overwrite,
    )
    return dataset_id, episodes
