"""A run's saved critic as the maze2d heat map's reward(xy) (section 4.1 of the paper).

Contract (runs do not save it yet): the folder of an LWAIL run on a maze2d task may hold
`critic.pt`, written as `torch.save(critic.state_dict())` of the run's final
`lwail.critic.Critic` and read back with `weights_only=True`. The critic is rebuilt from
config.json's `config`: `critic.hidden` and `critic.input_form`, and its encoder from
`config.encoder_path` (the phi file the run used, `auto` resolved) if present, else
`config.encoder` when that is `none` or a file path.

Each grid point (x, y) is scored as a ball at rest there, s = s' = (x, y, 0, 0):
reward = sigmoid(-f(phi(s), phi(s'))), through `lwail.critic.pseudo_reward`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

CRITIC_FILE = "critic.pt"
MAZES = {"maze2d-umaze": "UMaze", "maze2d-medium": "Medium", "maze2d-large": "Large"}
OBS_DIM = 4
"""maze2d's observation: x, y, vx, vy."""


def _encoder(config: dict[str, Any]) -> Any:
    from lwail.encoders import Identity
    from lwail.icvf import load_encoder

    name = config.get("encoder_path") or config.get("encoder")
    if name == "none":
        return Identity(OBS_DIM)
    if not name or name == "auto":
        raise ValueError("config.json records encoder 'auto' but no encoder_path")
    return load_encoder(name, OBS_DIM)


def critic_reward(run_dir: Path) -> Callable[[np.ndarray], np.ndarray]:
    """reward(points (N, 2) of (x, y) in PointMaze metres) -> (N,) from `run_dir`'s critic.pt."""
    import torch

    from lwail.critic import Critic, pseudo_reward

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
