"""The names the `lwail` command offers, as plain data: the built-in tasks (with what
`lwail envs` prints of each), scales and encoders; the methods' are
`lwail.experiments.registry.METHODS`.

The modules that define them import torch, gymnasium and MuJoCo (seconds), so the CLI builds its
parser and its `choices` from here and answers `--help` at once. The registries stay the truth:
tests/test_cli.py checks that every name here is theirs, in their order. Where an installed
package declares tasks (`lwail.tasks`), the names come from the registry itself, plugins
included.
"""

from __future__ import annotations

from typing import NamedTuple

from lwail.plugins import has_plugins

TASK_GROUP = "lwail.tasks"
"""The entry-point group of `lwail.tasks`."""


class TaskListing(NamedTuple):
    """A task's row in `lwail envs`: the `lwail.tasks.Task` fields it prints."""

    name: str
    env_id: str
    obs_dim: int
    act_dim: int
    max_episode_steps: int
    ref_min_score: float
    ref_max_score: float


TASKS = (
    TaskListing("hopper", "Hopper-v5", 11, 3, 1000, -20.272305, 3234.3),
    TaskListing("halfcheetah", "HalfCheetah-v5", 17, 6, 1000, -280.178953, 12135.0),
    TaskListing("walker2d", "Walker2d-v5", 17, 6, 1000, 1.629008, 4592.3),
    TaskListing("ant", "Ant-v5", 105, 8, 1000, -325.6, 3879.7),
    TaskListing("ant-no-contacts", "Ant-v5", 27, 8, 1000, -325.6, 3879.7),
    TaskListing("halfcheetah-mismatch", "HalfCheetah-v5", 17, 6, 1000, -280.178953, 12135.0),
    TaskListing("maze2d-umaze", "PointMaze_UMaze-v3", 4, 2, 300, 23.85, 161.86),
    TaskListing("maze2d-medium", "PointMaze_Medium-v3", 4, 2, 600, 13.13, 277.39),
    TaskListing("maze2d-large", "PointMaze_Large-v3", 4, 2, 800, 6.7, 273.99),
    TaskListing(
        "maze2d-umaze-dense", "PointMaze_UMaze-v3", 4, 2, 300, 68.537689, 193.66285642381482
    ),
    TaskListing(
        "maze2d-medium-dense", "PointMaze_Medium-v3", 4, 2, 600, 44.264742, 297.4552547777125
    ),
    TaskListing(
        "maze2d-large-dense", "PointMaze_Large-v3", 4, 2, 800, 30.569041, 303.4857382709002
    ),
)
"""`lwail.tasks.TASKS`, in its order."""

SCALES = ("paper", "quick", "demo", "smoke")
"""`lwail.config.SCALES`'s names."""

ENCODERS = ("auto", "none", "pwdice", "curl")
"""`lwail.training.encoders.ENCODERS`: the encoders a run can name instead of a saved phi's path."""


def task_listings() -> tuple[TaskListing, ...]:
    """Every task's row, the plugins' included."""
    if not has_plugins(TASK_GROUP):
        return TASKS
    from lwail.tasks import all_tasks

    fields = TaskListing._fields
    return tuple(TaskListing(*(getattr(t, f) for f in fields)) for t in all_tasks().values())


def task_names() -> tuple[str, ...]:
    return tuple(listing.name for listing in task_listings())
