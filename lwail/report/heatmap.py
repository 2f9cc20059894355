"""What the maze2d heat map (section 4.1 of the paper) draws: the final critic's reward over
the maze, and the expert's path over it.

A maze2d LWAIL run writes both at its end, `heatmap.npz` in its folder
(`lwail.rl.rewards.save_heatmap`): the critic's values on the map's grid (`maze_grid`) and the
expert pairs it was trained against. They are computed there because they need the run's
encoder, which a clone of the repository may not hold (a 20k-step ICVF lives in the local
cache), so that every clone draws the same map from what is committed.

A run older than that file is drawn from its `critic.pt` (`torch.save(critic.state_dict())`,
read back with `weights_only=True`) where the encoder it used is in this repository
(`repository_path`: committed or bundled files only): the critic is rebuilt from config.json's
`critic.hidden` and `critic.input_form`, its encoder from `config.encoder_path` (the phi file
the run used, `auto` resolved) if present, else `config.encoder` when that is `none` or a file
path. Where neither can be drawn, the report says in one line that the map needs a rerun of the
run (`NotDrawable`): it is not drawn from a local file a clone lacks, and the report does not
fail, since the rest of it stands without the map.

Each grid point (x, y) is scored as a ball at rest there, s = s' = (x, y, 0, 0):
reward = sigmoid(-f(phi(s), phi(s'))), through `lwail.rl.critic.pseudo_reward`. The critic's input
is 8 numbers and a picture shows 2: this slice lets the reward vary with position alone. It is
close to what the critic sees wherever the expert's consecutive states are a small fraction of
a cell apart (`ExpertPath.step`, printed in the report beside its speed, so that the reader can
judge how far the at-rest velocity is from the expert's).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from lwail.envs.maze2d import Layout

CRITIC_FILE = "critic.pt"
OBS_DIM = 4
"""maze2d's observation: x, y, vx, vy."""


def maze_of(task: str) -> str | None:
    """The PointMaze layout of a maze2d task ('maze2d-medium-dense' -> 'Medium'), else None."""
    from lwail.tasks import all_tasks

    found = all_tasks().get(task)
    if found is None or found.family != "maze2d":
        return None
    return found.env_id.removeprefix("PointMaze_").rsplit("-v", 1)[0]  # PointMaze_Medium-v3


class NotDrawable(Exception):
    """Why a heat map cannot be drawn from what the repository holds: one line, with no local
    path."""


def repository_path(recorded: str) -> Path | None:
    """The file in the working directory's repository that a recorded path names, wherever the
    run was made: the longest tail of its parts that is a file here and that git tracks (a
    committed or bundled file, so that a fresh clone draws the same map; an ignored cache does
    not count)."""
    import subprocess

    here = Path.cwd()
    parts = Path(recorded).parts
    for start in range(1, len(parts)):
        relative = Path(*parts[start:])
        if not (here / relative).is_file():
            continue
        try:
            listed = subprocess.run(
                ["git", "ls-files", "--error-unmatch", relative.as_posix()],
                cwd=here,
                capture_output=True,
                timeout=5,
            )
        except (OSError, subprocess.SubprocessError):
            return here / relative  # not a git checkout: what is there is what there is
        if listed.returncode == 0:
            return here / relative
    return None


def _encoder(config: dict[str, Any]) -> Any:
    from lwail.rl.embedding import Identity
    from lwail.rl.icvf import load_encoder

    name = config.get("encoder_path") or config.get("encoder")
    if name == "none":
        return Identity(OBS_DIM)
    if not name or name == "auto":
        raise NotDrawable("its config.json records encoder 'auto' but not the file it used")
    found = repository_path(name)
    if found is None:
        raise NotDrawable("the ICVF encoder it used is not in the repository")
    return load_encoder(found, OBS_DIM)


def critic_reward(run_dir: Path) -> Callable[[np.ndarray], np.ndarray]:
    """reward(points (N, 2) of (x, y) in PointMaze metres) -> (N,) from `run_dir`'s critic.pt."""
    import torch

    from lwail.rl.critic import Critic, pseudo_reward

    config = json.loads((run_dir / "config.json").read_text())["config"]
    encoder = _encoder(config)
    critic = Critic(
        encoder.dim,
        hidden=tuple(config["critic"]["hidden"]),
        input_form=config["critic"]["input_form"],
    )
    state = torch.load(run_dir / CRITIC_FILE, map_location="cpu", weights_only=True)
    critic.load_state_dict(state)
    critic.eval()

    def reward(points: np.ndarray) -> np.ndarray:
        obs = torch.zeros(len(points), OBS_DIM)
        obs[:, :2] = torch.as_tensor(points, dtype=torch.float32)
        with torch.no_grad():
            phi = encoder(obs)
            return pseudo_reward(critic, phi, phi).numpy()

    return reward


@dataclass(frozen=True)
class ExpertPath:
    """The (x, y) states of the expert trajectories a run imitated."""

    paths: list[np.ndarray]
    """One (T, 2) array per trajectory."""
    source: str
    step: float
    """Mean distance between consecutive states, metres (a maze cell is 1 m)."""
    speed: float
    """Mean |(vx, vy)| of the states."""


@dataclass(frozen=True)
class MapValues:
    """A heat map's rewards at the points of `maze_grid(maze, per_cell)`, where they come
    from, and the expert's path when the run saved it."""

    values: np.ndarray
    per_cell: int
    source: str
    expert: ExpertPath | None


def map_values(run_dir: Path, maze: Layout) -> MapValues:
    """The run's own HEATMAP_FILE; for a run older than it, its critic.pt scored here, when the
    encoder it used is in the repository; else NotDrawable, saying that it needs a rerun."""
    from lwail.envs.maze2d import HEATMAP_PER_CELL, maze_grid
    from lwail.rl.rewards import HEATMAP_FILE

    stored = run_dir / HEATMAP_FILE
    if stored.is_file():
        with np.load(stored, allow_pickle=False) as data:
            per_cell = int(data["per_cell"])
            points, _, _ = maze_grid(maze, per_cell)
            same = data["points"].shape == points.shape and np.allclose(data["points"], points)
            if str(data["maze"]) != maze.name or not same:
                raise NotDrawable(f"its {HEATMAP_FILE} is not on the {maze.name} maze's grid")
            source = f"its {HEATMAP_FILE}, written by the run"
            return MapValues(data["reward"], per_cell, source, saved_expert(data))
    if not (run_dir / CRITIC_FILE).is_file():
        raise NotDrawable(f"it holds neither {HEATMAP_FILE} nor {CRITIC_FILE}")
    try:
        reward = critic_reward(run_dir)
    except NotDrawable as why:
        raise NotDrawable(
            f"it predates the {HEATMAP_FILE} that maze2d LWAIL runs write at their end, and "
            f"its {CRITIC_FILE} cannot be scored here: {why}"
        ) from None
    points, _, _ = maze_grid(maze, HEATMAP_PER_CELL)
    source = f"its {CRITIC_FILE}, scored by the report"
    return MapValues(reward(points), HEATMAP_PER_CELL, source, None)


def saved_expert(data: Any) -> ExpertPath | None:
    """The expert's path from a HEATMAP_FILE's pairs (None if it holds none): pairs whose s'
    is the next pair's s join one path, so that whole trajectories come back as lines."""
    obs, next_obs = data["expert_obs"], data["expert_next_obs"]
    if not len(obs):
        return None
    breaks = np.flatnonzero(np.any(next_obs[:-1, :2] != obs[1:, :2], axis=1)) + 1
    paths = [
        np.vstack([o[:, :2], n[-1:, :2]])
        for o, n in zip(np.split(obs, breaks), np.split(next_obs, breaks), strict=True)
    ]
    total = int(data["expert_pairs"])
    kept = "" if total == len(obs) else f", the first {len(obs)} of {total} drawn"
    return ExpertPath(
        paths,
        f"the {total} expert pairs the critic was trained against{kept}",
        float(np.linalg.norm(next_obs[:, :2] - obs[:, :2], axis=1).mean()),
        float(np.linalg.norm(obs[:, 2:4], axis=1).mean()),
    )


def expert_path(config: dict[str, Any]) -> ExpertPath | str:
    """The run's expert trajectories (its `expert_dataset_id`, else `expert_dataset`, chosen as
    the run chose them), or why they cannot be drawn. Only a dataset already on this machine is
    read: the report downloads nothing."""
    from lwail.data.demonstrations import select_trajectories
    from lwail.data.store import load_episodes, local_dataset_ids
    from lwail.tasks import get_task

    dataset = config.get("expert_dataset_id") or config.get("expert_dataset")
    if not dataset:
        return "the run's config.json does not name its expert dataset"
    if dataset not in local_dataset_ids():
        return f"its expert dataset {dataset} is not on this machine"
    episodes = load_episodes(dataset, get_task(config["task"]))
    chosen = select_trajectories(
        episodes, config.get("num_trajectories", 1), config.get("trajectory_pool")
    )
    states = [ep.observations for ep in chosen]
    steps = np.concatenate([np.linalg.norm(np.diff(s[:, :2], axis=0), axis=1) for s in states])
    speed = np.concatenate([np.linalg.norm(s[:, 2:4], axis=1) for s in states])
    source = f"{len(chosen)} trajectory(ies) of {dataset}"
    return ExpertPath([s[:, :2] for s in states], source, float(steps.mean()), float(speed.mean()))
