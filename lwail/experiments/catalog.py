"""The names the `lwail` command offers, as plain data: the built-in methods and tasks (with
what `lwail methods` and `lwail envs` print of each), scales and encoders.

The modules that define them import torch, gymnasium and MuJoCo (seconds), so the CLI builds its
parser, its `choices` and its method listing from here and answers `--help` at once. The
registries stay the truth: tests/test_cli.py checks that every name here is theirs, in their
order. Where an installed package declares methods or tasks (`lwail.experiments.registry`), the
names come from the registries themselves, plugins included.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import NamedTuple

METHOD_GROUP, TASK_GROUP = "lwail.methods", "lwail.tasks"
"""The entry-point groups of `lwail.experiments.registry` and `lwail.tasks`."""


class MethodListing(NamedTuple):
    """A method's line in `lwail methods`."""

    name: str
    description: str
    batched: bool
    """It trains several seeds in one process (`lwail train --seeds`)."""


METHODS = (
    MethodListing(
        "lwail",
        "LWAIL: ICVF embedding, Wasserstein critic, sigmoid pseudo-reward, TD3 (Algorithm 1)",
        True,
    ),
    MethodListing(
        "lwail-pwdice",
        "LWAIL with PW-DICE's contrastive embedding, pretrained on random data (Table 5)",
        True,
    ),
    MethodListing(
        "lwail-curl",
        "LWAIL with CURL's contrastive embedding, trained online during RL (Table 5)",
        True,
    ),
    MethodListing(
        "lwail-noemb", "LWAIL with no embedding: the critic sees raw states (Table 5)", True
    ),
    MethodListing("td3", "TD3 on the true reward (Table 10)", True),
    MethodListing("td3-sigmoid", "TD3 on sigmoid(true reward) (Table 10)", True),
    MethodListing("bc", "BC (imitation), tuned hyperparameters (B.4)", False),
    MethodListing("gail", "GAIL (imitation), PPO generator (B.4)", False),
    MethodListing("airl", "AIRL (imitation), PPO generator (B.4)", False),
    MethodListing(
        "gail-icvf",
        "GAIL with a state-only discriminator on frozen ICVF embeddings (Table 8)",
        False,
    ),
    MethodListing(
        "pwil",
        "PWIL as the paper ran it (Kaixhin's defaults, B.4): SAC, state-action atoms, expert "
        "transitions in every batch",
        False,
    ),
    MethodListing(
        "pwil-td3-states",
        "PWIL's reward on state atoms, LWAIL's TD3, no expert replay (LWAIL but for the reward)",
        False,
    ),
    MethodListing(
        "wdail", "WDAIL: Wasserstein critic on (s, a), exp(D) reward, PPO generator (B.4)", False
    ),
    MethodListing("wdail-icvf", "WDAIL whose critic sees frozen ICVF embeddings (Table 8)", False),
    MethodListing("lwail-ppo", "LWAIL with SB3's PPO in place of TD3 (Table 7)", False),
    MethodListing(
        "iqlearn", "IQ-Learn: inverse soft-Q with the chi^2 regularizer, SAC actor (B.4)", False
    ),
    MethodListing("iqlearn-icvf", "IQ-Learn whose Q sees frozen ICVF embeddings (Table 8)", False),
)
"""`lwail.experiments.registry.builtin_methods()`, in its order."""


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
"""`lwail.rl.encoders.ENCODERS`: the encoders a run can name instead of a saved phi's path."""


def has_plugins(group: str) -> bool:
    """Whether an installed package declares entry points in `group` (read from the packages'
    metadata, without importing them)."""
    return bool(entry_points(group=group))


def method_listings() -> tuple[MethodListing, ...]:
    """Every method's line, the plugins' included."""
    if not has_plugins(METHOD_GROUP):
        return METHODS
    from lwail.experiments.registry import all_methods

    return tuple(
        MethodListing(m.name, m.description, m.reward is not None) for m in all_methods().values()
    )


def method_names() -> tuple[str, ...]:
    return tuple(listing.name for listing in method_listings())


def task_listings() -> tuple[TaskListing, ...]:
    """Every task's row, the plugins' included."""
    if not has_plugins(TASK_GROUP):
        return TASKS
    from lwail.tasks import all_tasks

    fields = TaskListing._fields
    return tuple(TaskListing(*(getattr(t, f) for f in fields)) for t in all_tasks().values())


def task_names() -> tuple[str, ...]:
    return tuple(listing.name for listing in task_listings())
