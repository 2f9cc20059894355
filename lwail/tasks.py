"""The task registry: which gymnasium env each task name means, and how its returns are scored.

Scores are D4RL-normalized, 100 * (R - ref_min) / (ref_max - ref_min), with D4RL's reference
returns, so our numbers sit beside the paper's. Gymnasium 1.x only has the -v5 MuJoCo
tasks; D4RL's data came from -v2, so observation sizes differ for Ant (105 here, 111 there).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from lwail.errors import UserError, choose
from lwail.plugins import entry_point_objects

SETTOTALMASS = "compiler attribute 'settotalmass' is deprecated"


def _drop_settotalmass_warning() -> None:
    """gymnasium's own half_cheetah.xml sets `settotalmass`, which MuJoCo flags as deprecated
    each time it loads the model. We keep gymnasium's model bit for bit (an equivalent one
    without the attribute rounds masses differently), so that one message is dropped; every
    other MuJoCo warning still prints as MuJoCo prints it."""

    def warn(message: str) -> None:
        if not message.startswith(SETTOTALMASS):
            print(f"WARNING: {message}", file=sys.stderr)

    mujoco.set_mju_user_warning(warn)


_drop_settotalmass_warning()


ICVF_STEPS = 200_000
"""The default of the authors' ICVF port (`train_icvf.py` of JackyYang258/ICVF_PyTorch), which
made their released encoders; nothing in their release sets another budget."""


@dataclass(frozen=True)
class Task:
    """One benchmark task: a gymnasium env plus the facts a run needs about it."""

    name: str
    env_id: str
    obs_dim: int
    act_dim: int
    max_episode_steps: int
    ref_min_score: float
    ref_max_score: float
    family: str
    """'mujoco' or 'maze2d'."""
    minari_expert_id: str | None
    """The Minari dataset holding this task's expert data, downloaded where the network allows."""
    paper_icvf_steps: int
    """ICVF gradient steps of this task's encoder at paper and quick scale: ICVF_STEPS for every
    task (docs/decisions/icvf-budget.md)."""
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    kwargs_factory: Callable[[], dict[str, Any]] | None = None
    """Keyword arguments computed on first use (a generated MuJoCo xml file, say)."""
    wrapper: Callable[[gym.Env], gym.Env] | None = None
    """Applied after gym.make: the fixed-start, flat-observation maze2d wrapper, say."""
    random_starts: Callable[[np.random.Generator], dict[str, Any]] | None = None
    """Reset options that spread the task-agnostic random data over the task (maze2d: a
    uniformly random free cell, as D4RL's maze2d data cover the whole maze); None: the task's
    own start."""
    description: str = ""

    def make_env(self, render_mode: str | None = None) -> gym.Env:
        """A fresh env for this task (seed it through `reset(seed=...)`)."""
        kwargs = dict(self.env_kwargs)
        if self.kwargs_factory is not None:
            kwargs.update(self.kwargs_factory())
        env = gym.make(self.env_id, render_mode=render_mode, **kwargs)
        if self.wrapper is not None:
            env = self.wrapper(env)
        return env

    def normalized_score(self, episode_return: float) -> float:
        """D4RL normalization: 0 is the random policy's return, 100 the expert's."""
        span = self.ref_max_score - self.ref_min_score
        return 100.0 * (episode_return - self.ref_min_score) / span


def _mujoco(
    name: str,
    env_id: str,
    obs: int,
    act: int,
    ref: tuple[float, float],
    icvf_steps: int,
    **kw: Any,
) -> Task:
    return Task(
        name=name,
        env_id=env_id,
        obs_dim=obs,
        act_dim=act,
        max_episode_steps=1000,
        ref_min_score=ref[0],
        ref_max_score=ref[1],
        family="mujoco",
        minari_expert_id=kw.pop("minari_expert_id", f"mujoco/{name}/expert-v0"),
        paper_icvf_steps=icvf_steps,
        **kw,
    )


def _short_torso_kwargs() -> dict[str, Any]:
    from lwail.envs.mismatch import short_torso_xml  # writes the xml only when the task is used

    return {"xml_file": str(short_torso_xml())}


def _maze(name: str, maze: str, steps: int, ref: tuple[float, float], dense: bool = False) -> Task:
    from lwail.envs import maze2d

    reward = "dense, exp(-distance to the goal)" if dense else "sparse"
    return Task(
        name=name,
        env_id=f"PointMaze_{maze}-v3",
        obs_dim=4,
        act_dim=2,
        max_episode_steps=steps,
        ref_min_score=ref[0],
        ref_max_score=ref[1],
        family="maze2d",
        paper_icvf_steps=ICVF_STEPS,
        minari_expert_id=f"D4RL/pointmaze/{maze.lower()}{'-dense' if dense else ''}-v2",
        env_kwargs=maze2d.env_kwargs(maze),
        wrapper=maze2d.wrapper(maze, dense),
        random_starts=maze2d.random_starts(maze),
        description=f"PointMaze {maze}: fixed start and goal as in D4RL maze2d, 4-dim "
        f"observation, {reward} reward",
    )


def _build() -> dict[str, Task]:
    tasks = [
        _mujoco("hopper", "Hopper-v5", 11, 3, (-20.272305, 3234.3), ICVF_STEPS),
        _mujoco("halfcheetah", "HalfCheetah-v5", 17, 6, (-280.178953, 12135.0), ICVF_STEPS),
        _mujoco("walker2d", "Walker2d-v5", 17, 6, (1.629008, 4592.3), ICVF_STEPS),
        _mujoco("ant", "Ant-v5", 105, 8, (-325.6, 3879.7), ICVF_STEPS),
        _mujoco(
            "ant-no-contacts",
            "Ant-v5",
            27,
            8,
            (-325.6, 3879.7),
            ICVF_STEPS,
            minari_expert_id=None,
            env_kwargs={"include_cfrc_ext_in_observation": False},
            description="Ant without contact forces in the observation: the state D4RL's Ant "
            "had (its 84 contact dims were zeros)",
        ),
        _mujoco(
            "halfcheetah-mismatch",
            "HalfCheetah-v5",
            17,
            6,
            (-280.178953, 12135.0),
            ICVF_STEPS,
            minari_expert_id=None,
            kwargs_factory=_short_torso_kwargs,
            description="HalfCheetah with the torso halved (SMODICE); the expert side of Table 9",
        ),
        _maze("maze2d-umaze", "UMaze", 300, (23.85, 161.86)),
        _maze("maze2d-medium", "Medium", 600, (13.13, 277.39)),
        _maze("maze2d-large", "Large", 800, (6.7, 273.99)),
        # D4RL's maze2d-*-dense-v1 reference scores (d4rl/pointmaze/__init__.py).
        _maze("maze2d-umaze-dense", "UMaze", 300, (68.537689, 193.66285642381482), dense=True),
        _maze("maze2d-medium-dense", "Medium", 600, (44.264742, 297.4552547777125), dense=True),
        _maze("maze2d-large-dense", "Large", 800, (30.569041, 303.4857382709002), dense=True),
    ]
    return {t.name: t for t in tasks}


TASKS: dict[str, Task] = _build()
"""The project's tasks; `all_tasks` adds the plugins'."""
ENTRY_POINT_GROUP = "lwail.tasks"


@functools.cache
def all_tasks() -> dict[str, Task]:
    """Name -> task: the project's, then those the installed packages declare in the
    `lwail.tasks` entry-point group (a Task or a sequence of them, as for methods:
    `lwail.experiments.registry`). A plugin may not reuse a name."""
    tasks = dict(TASKS)
    for task in entry_point_objects(ENTRY_POINT_GROUP, Task):
        if task.name in tasks:
            raise UserError(f"two tasks are named {task.name!r}; rename the plugin's")
        tasks[task.name] = task
    return tasks


def get_task(name: str) -> Task:
    """The task called `name`; an unknown name raises a UserError listing the valid ones."""
    tasks = all_tasks()
    return tasks[choose("task", name, tuple(tasks))]
