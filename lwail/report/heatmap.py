"""A run's saved critic as the maze2d heat map's reward(xy) (section 4.1 of the paper), and the
expert's path to draw over it.

The folder of an LWAIL run on a maze2d task holds `critic.pt`, written as
`torch.save(critic.state_dict())` of the run's final `lwail.rl.critic.Critic`
(`lwail.rl.rewards.WassersteinReward`) and read back with `weights_only=True`. The critic is
rebuilt from config.json's `config`: `critic.hidden` and `critic.input_form`, and its encoder from
`config.encoder_path` (the phi file the run used, `auto` resolved) if present, else
`config.encoder` when that is `none` or a file path, found in this repository
(`repository_path`: committed or bundled files only), so that every clone draws the same map.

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
from typing import Any

import numpy as np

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
    """The file in this repository that a recorded path names, wherever the run was made: the
    longest tail of its parts that is a file here and that git tracks (a committed or bundled
    file, so that a fresh clone draws the same map; an ignored cache does not count)."""
    import subprocess

    from lwail.paths import PROJECT_ROOT

    parts = Path(recorded).parts
    for start in range(1, len(parts)):
        candidate = PROJECT_ROOT.joinpath(*parts[start:])
        if not candidate.is_file():
            continue
        relative = candidate.relative_to(PROJECT_ROOT).as_posix()
        try:
            listed = subprocess.run(
                ["git", "ls-files", "--error-unmatch", relative],
                cwd=PROJECT_ROOT,
                capture_output=True,
                timeout=5,
            )
        except (OSError, subprocess.SubprocessError):
            return candidate  # not a git checkout: what is there is what there is
        if listed.returncode == 0:
            return candidate
    return None


def short_path(recorded: str) -> str:
    """A recorded path from its `.cache`, `encoders` or `results` folder on (no machine's
    local path): '.cache/encoders/maze2d-medium-dense/icvf-....pt'."""
    parts = Path(recorded).parts
    for index, part in enumerate(parts):
        if part in (".cache", "encoders", "results"):
            return "/".join(parts[index:])
    return parts[-1]


def _encoder(config: dict[str, Any]) -> Any:
    from lwail.rl.encoders import Identity
    from lwail.rl.icvf import load_encoder

    name = config.get("encoder_path") or config.get("encoder")
    if name == "none":
        return Identity(OBS_DIM)
    if not name or name == "auto":
        raise NotDrawable("its config.json records encoder 'auto' but not the file it used")
    found = repository_path(name)
    if found is None:
        raise NotDrawable(
            f"the ICVF encoder it used, `{short_path(name)}`, is not in the repository "
            "(neither committed nor bundled under encoders/)"
        )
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
