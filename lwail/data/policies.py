"""Expert policies that record demonstrations: SB3 zips, the maze2d waypoint controller.

Security: SB3 zips hold cloudpickled objects and VecNormalize statistics are a pickle; unpickling
runs arbitrary code, so these load only from a path the user names: statistics beside a named zip
(`<stem>-vecnormalize.pkl`, where the RL Zoo puts them) are not loaded unless named too
(`--vecnormalize`); the zip is refused until they are, since its policy acts on normalized
observations. Nothing is fetched or searched for.
"""

from __future__ import annotations

import contextlib
import json
import pickle
import sys
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from lwail.envs.maze2d import WaypointController
from lwail.errors import UserError
from lwail.tasks import Task

WAYPOINT_NOISE = 0.5
"""Std of the Gaussian noise on the waypoint controller's stochastic actions (D4RL's noisy
maze2d generation)."""

ANT_V3_OBS = 111
ANT_STATE = 27
"""Ant-v3's observation is the 27-dim state (qpos[2:], qvel) then 84 contact forces; Ant-v5's
105-dim one starts with the same 27 dims, then 78 contact forces of its own layout."""

# The RL Zoo experts were pickled under gym; these entries let them unpickle under gymnasium.
# The schedules are only needed for training, and their pickles may not load on this Python.
_CUSTOM_OBJECTS = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}


@dataclass(frozen=True)
class Policy:
    """A callable observation -> action with a name for the dataset's metadata."""

    act: Callable[[np.ndarray], np.ndarray]
    algorithm: str

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.act(obs)


def load_policy(
    spec: str,
    task: Task,
    deterministic: bool,
    *,
    seed: int = 0,
    vecnormalize: str | Path | None = None,
) -> Policy:
    """The policy named by `spec`: "waypoint" (maze2d tasks) or a policy file.

    `.zip`: a Stable-Baselines3 / sb3-contrib model (TQC, SAC, TD3, TRPO, PPO, ...), gym-era RL
    Zoo zips included, with VecNormalize statistics from `vecnormalize` only.
    Stochastic actions come from SB3's sampling (torch's global generator) or, for the waypoint
    controller, N(0, 0.5) noise from a generator seeded with `seed`.
    """
    if spec == "waypoint":
        if task.family != "maze2d":
            raise UserError(f"the waypoint controller drives maze2d tasks, not {task.name}")
        maze = task.env_id.removeprefix("PointMaze_").removesuffix("-v3")
        noise = 0.0 if deterministic else WAYPOINT_NOISE
        controller = WaypointController(maze, noise=noise, rng=np.random.default_rng(seed))
        return Policy(controller, "waypoint-controller")
    path = Path(spec)
    if not path.is_file():
        raise UserError(f"policy file {path} does not exist (or use --policy waypoint for maze2d)")
    if path.suffix == ".pt":
        if not deterministic:
            raise UserError(
                f"policy {path} is a deterministic TD3 actor; record it with --deterministic "
                "and --noise X for noisy actions"
            )
        return _td3_policy(path, task)
    if path.suffix != ".zip":
        raise UserError(
            f"policy {path}: unknown policy file type {path.suffix!r}; "
            "expected an SB3 .zip, a .pt actor or 'waypoint'"
        )
    return _sb3_policy(path, task, deterministic, vecnormalize)


def _td3_policy(path: Path, task: Task) -> Policy:
    """An actor saved by `lwail expert train` (weights only, no unpickling); deterministic,
    like TD3's evaluation. Stochastic recording uses `--noise`."""
    import torch

    from lwail.rl.td3 import load_actor

    actor, metadata = load_actor(path)
    if actor.obs_dim != task.obs_dim or actor.act_dim != task.act_dim:
        raise UserError(
            f"policy {path} maps {actor.obs_dim}-dim observations to {actor.act_dim}-dim "
            f"actions; {task.name} has {task.obs_dim} and {task.act_dim}"
        )

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    return Policy(act, f"lwail-td3 ({metadata.get('task')}, {metadata.get('steps')} steps)")


def _zip_data(path: Path) -> dict[str, Any]:
    """The zip's `data` entry: plain JSON (the pickled parts stay unread here)."""
    try:
        with zipfile.ZipFile(path) as zf:
            return json.loads(zf.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as e:
        raise UserError(f"policy {path} is not a Stable-Baselines3 zip: {e}") from None


def _candidates(data: dict[str, Any]) -> list[type]:
    """Algorithm classes to try, the one the zip's policy class points at first."""
    from sb3_contrib import TQC, TRPO
    from stable_baselines3 import A2C, PPO, SAC, TD3

    module = str(data.get("policy_class", {}).get("__module__", ""))
    by_module = {"sb3_contrib.tqc": TQC, "stable_baselines3.sac": SAC, "stable_baselines3.td3": TD3}
    first = [cls for prefix, cls in by_module.items() if module.startswith(prefix)]
    if module.startswith("stable_baselines3.common.policies"):
        # ActorCriticPolicy serves TRPO, PPO and A2C alike: tell them by their own fields.
        first = [TRPO] if "cg_max_steps" in data else [PPO] if "clip_range" in data else [A2C]
    return first + [c for c in (TQC, SAC, TD3, TRPO, PPO) if c not in first]


@contextlib.contextmanager
def _gym_alias() -> Iterator[None]:
    """Make `gym` resolve to gymnasium while old pickles load, then restore sys.modules."""
    names = {
        "gym": gymnasium,
        "gym.spaces": gymnasium.spaces,
        "gym.spaces.box": gymnasium.spaces.box,
    }
    saved = {name: sys.modules.get(name) for name in names}
    sys.modules.update(names)
    try:
        yield
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module


def _load_model(path: Path) -> Any:
    errors = []
    with _gym_alias():
        for cls in _candidates(_zip_data(path)):
            try:
                return cls.load(path, device="cpu", custom_objects=_CUSTOM_OBJECTS)
            except Exception as e:  # a wrong class fails in many ways; try the next one
                errors.append(f"{cls.__name__}: {type(e).__name__}")
    raise UserError(f"policy {path} loads with none of the SB3 algorithms ({'; '.join(errors)})")


def _normalizer(path: Path) -> Callable[[np.ndarray], np.ndarray]:
    """VecNormalize's observation transform, from its pickled statistics."""
    try:
        with _gym_alias(), open(path, "rb") as f:
            stats = pickle.load(f)
        mean, var = np.asarray(stats.obs_rms.mean), np.asarray(stats.obs_rms.var)
        eps, clip, enabled = float(stats.epsilon), float(stats.clip_obs), bool(stats.norm_obs)
    except Exception as e:
        raise UserError(f"VecNormalize statistics {path} cannot be read: {e}") from None
    if not enabled:
        return lambda obs: obs
    return lambda obs: np.clip((obs - mean) / np.sqrt(var + eps), -clip, clip)


def _adapter(model_dim: int, task: Task, path: Path) -> Callable[[np.ndarray], np.ndarray]:
    """Map the task's observation to the one the policy was trained on."""
    if model_dim == task.obs_dim:
        return lambda obs: obs
    if task.env_id == "Ant-v5" and model_dim == ANT_V3_OBS:
        # Ant-v3's contact forces were all zeros under MuJoCo >= 2, so zeros stand in for them.
        pad = np.zeros(ANT_V3_OBS - ANT_STATE)
        return lambda obs: np.concatenate([obs[:ANT_STATE], pad])
    raise UserError(
        f"policy {path} takes {model_dim}-dim observations, task {task.name} has {task.obs_dim}"
    )


def _sb3_policy(
    path: Path, task: Task, deterministic: bool, vecnormalize: str | Path | None
) -> Policy:
    beside = path.with_name(f"{path.stem}-vecnormalize.pkl")
    if vecnormalize is None and beside.is_file():
        raise UserError(
            f"policy {path} has VecNormalize statistics beside it, a pickle loaded only if "
            f"named: `lwail data expert --vecnormalize {beside}` if you trust it"
        )
    stats = Path(vecnormalize) if vecnormalize is not None else None
    if stats is not None and not stats.is_file():
        raise UserError(f"VecNormalize statistics {stats} do not exist")
    model = _load_model(path)
    adapt = _adapter(int(np.prod(model.observation_space.shape)), task, path)
    act_dim = int(np.prod(model.action_space.shape))
    if act_dim != task.act_dim:
        raise UserError(
            f"policy {path} outputs {act_dim}-dim actions, task {task.name} has {task.act_dim}"
        )
    normalize = _normalizer(stats) if stats is not None else (lambda obs: obs)

    def act(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(normalize(adapt(obs)), deterministic=deterministic)
        return np.asarray(action, dtype=np.float32)

    return Policy(act, f"{type(model).__name__} ({path.name})")
