"""Typed run configs with the paper's defaults, and the scales that shrink their budgets.

A scale changes budgets (steps, evaluation episodes, pretraining lengths), never the algorithm:
`paper` is the config's defaults, `quick` what a 2-core machine finishes in about an hour,
`demo` what `make demo` trains in a few minutes (learning starts, far from the paper's scores).
`smoke` is for tests: it also shortens the warm-up and the critic schedule so that every phase
of the loop runs within seconds. It exercises code paths and learns nothing.

Each config class declares its own fields' budgets at each scale (`SCALE_BUDGETS`) and their
ranges (`FIELD_BOUNDS`, from the shared ones of `lwail.bounds`), its subclasses and nested
configs theirs; `scaled` and `check_bounds` read them from the config they are given. A method
is then its own module and a suite row: this one names no baseline's field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

from lwail.bounds import (
    BUDGET,
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
    Bound,
    FieldBounds,
    ScaleBudgets,
)
from lwail.errors import UserError, choose
from lwail.memory import check_run
from lwail.parsing import DEVICE, MAX_SEED
from lwail.rl.contrastive import CURLConfig, PWDICEConfig
from lwail.rl.critic import CriticConfig
from lwail.rl.icvf import ICVFConfig
from lwail.rl.td3 import TD3Config

SCALES = ("paper", "quick", "demo", "smoke")
"""`paper` is every config's defaults; the others apply what the config classes declare for
them in their `SCALE_BUDGETS`."""

COMPILE_MIN_UPDATES = 50_000
"""`compile="auto"` compiles the runs of TD3 learners that make at least this many updates:
compiling takes 10-60 s, repaid by the faster update (`make bench`)."""


@dataclass(frozen=True)
class RunConfig:
    """What every method's run has: the task, the seed, the budget, the evaluation protocol."""

    task: str = "hopper"
    seed: int = 0
    scale: str = "paper"
    total_steps: int = 1_000_000
    """Env steps of the agent (the paper: 1M)."""
    eval_every: int = 10_000
    eval_episodes: int = 10
    """Deterministic episodes per evaluation, on a separate env seeded seed + 100."""
    device: str = "cpu"
    expert_dataset: str | None = None
    """Minari dataset id of the expert data; None: the project's local one, else Minari's."""
    num_trajectories: int | None = 1
    """Expert trajectories used (1: the highest-return of the first 10; None: all)."""
    trajectory_pool: int | None = None
    """Choose the `num_trajectories` highest-return trajectories among the dataset's first
    `trajectory_pool` (Table 6: the best 10 of 50, the release's). None: the release's rule for
    one trajectory (the best of the first 10), the first k for k > 1."""
    subsample: int = 1
    """Keep one expert pair in every `subsample` (Table 6 uses 10)."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "quick": {"total_steps": 200_000},
        "demo": {"total_steps": 30_000, "eval_every": 3_000, "eval_episodes": 5},
        "smoke": {"total_steps": 1500, "eval_every": 500, "eval_episodes": 2},
    }
    """What each scale but paper sets of this class's fields; a subclass or nested config lists
    its own fields' in its own table (`scaled` merges them)."""
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        "seed": Bound(0, MAX_SEED),
        "total_steps": BUDGET,
        **dict.fromkeys(
            ("eval_every", "eval_episodes", "num_trajectories", "trajectory_pool", "subsample"),
            POSITIVE,
        ),
    }
    """The range of each numeric field of this class; a subclass or nested config lists its own
    fields' (`check_bounds`)."""


@dataclass(frozen=True)
class OffPolicyConfig(RunConfig):
    """A TD3 learner's run: TD3 settings and its warm-up phases."""

    td3: TD3Config = field(default_factory=TD3Config)
    start_steps: int = 10_000
    """Uniform random actions for the first steps."""
    learning_starts: int = 4000
    """TD3 updates (one per env step) begin once this many transitions are in; for LWAIL the
    critic pretrains on exactly these random-action transitions."""
    compile: Literal["auto", "on", "off"] = "auto"
    """torch.compile of the TD3 update (`lwail.training.learner.compile_mode`): 'auto' compiles
    runs of at least COMPILE_MIN_UPDATES updates, where its start-up is repaid."""
    matmul_precision: Literal["highest", "high", "medium"] = "highest"
    """float32 matmuls of the loop (torch.set_float32_matmul_precision): 'highest' is full
    float32, the paper's; 'high' uses TF32 on GPUs that have it; 'medium' also rounds the
    products to bfloat16 (float32 sums) on CPUs with AMX or AVX512-BF16, about 3x faster
    256-wide matmuls. Opt-in: results then differ beyond float tolerance (`make bench`)."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "smoke": {"start_steps": 500, "learning_starts": 500},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        "start_steps": NON_NEGATIVE,
        "learning_starts": POSITIVE,
    }


@dataclass(frozen=True)
class EncoderConfig:
    """The state embedding a critic or discriminator sees: LWAIL's, and the baselines' that
    run on it (Tables 7 and 8)."""

    encoder: str = "auto"
    """'auto': the task's ICVF phi at the run's ICVF budget, cached, bundled or (short budgets
    only) trained now (`lwail.training.encoders`); 'none': raw states; 'pwdice', 'curl': Table 5's
    contrastive embeddings; or a path to a saved phi (ours or the authors')."""
    icvf: ICVFConfig = field(default_factory=ICVFConfig)
    icvf_steps: int | None = None
    """ICVF gradient steps of the phi 'auto' uses: None is the task's paper budget
    (`Task.paper_icvf_steps`, 200k: paper and quick scale); demo and smoke set theirs."""
    random_dataset_size: int = 1_000_000
    """Transitions of the task-agnostic random dataset ICVF trains on (D4RL random-v2)."""
    encoder_check: Literal["require", "record"] = "require"
    """'require': an ICVF phi that fails `lwail icvf check` (still, in effect, its random init)
    is refused before the run starts; 'record': it is run on, its check (if made) recorded in
    config.json (the demo's and smoke runs' short encoders; `--allow-untrained-encoder`)."""
    pwdice: PWDICEConfig = field(default_factory=PWDICEConfig)
    """PW-DICE's contrastive embedding, pretrained on the same random data (Table 5)."""
    curl: CURLConfig = field(default_factory=CURLConfig)
    """CURL's embedding, trained online during RL (Table 5)."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        # a 2000-step ICVF: not a trained embedding, and said so
        "demo": {"icvf_steps": 2_000, "random_dataset_size": 50_000, "encoder_check": "record"},
        "smoke": {"icvf_steps": 100, "random_dataset_size": 3000, "encoder_check": "record"},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = dict.fromkeys(
        ("icvf_steps", "random_dataset_size"), BUDGET
    )


@dataclass(frozen=True)
class LWAILConfig(OffPolicyConfig, EncoderConfig):
    """LWAIL (Algorithm 1): ICVF embedding, Wasserstein critic, sigmoid pseudo-reward, TD3."""

    critic: CriticConfig = field(default_factory=CriticConfig)
    cache_embeddings: bool = True
    """Keep phi(s), phi(s') of every stored transition (frozen encoders; 2 x 256 floats per
    transition) so that a replay batch is scored without re-encoding it."""


def with_overrides(config: Any, overrides: dict[str, Any]) -> Any:
    """`dataclasses.replace` with dotted keys into nested configs; an unknown key is refused."""
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    names = {f.name for f in dataclasses.fields(config)}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise UserError(
                f"{type(config).__name__} has no field {head!r}; its fields: "
                + ", ".join(sorted(names))
            )
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[head] = value
    for head, sub in nested.items():
        section = getattr(config, head)
        if not dataclasses.is_dataclass(section):
            raise UserError(
                f"{head} is a value, not a section: {head}.{next(iter(sub))} is unknown"
            )
        top[head] = with_overrides(section, sub)
    return dataclasses.replace(config, **top)


def scaled(config: Any, scale: str) -> Any:
    """The config with the scale's budgets applied and `scale` recorded."""
    choose("scale", scale, SCALES)
    return with_overrides(config, {**scale_budgets(config, scale), "scale": scale})


def scale_budgets(config: Any, scale: str, prefix: str = "") -> dict[str, Any]:
    """Dotted key -> value of every budget `scale` sets in `config` and in the configs nested
    in it, as each one's class declares them; an outer class's dotted entry wins over the
    nested class's own."""
    found: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            found |= scale_budgets(value, scale, f"{prefix}{f.name}.")
    return found | {prefix + key: value for key, value in own_budgets(config, scale).items()}


def own_budgets(config: Any, scale: str) -> dict[str, Any]:
    """The budgets the class of `config` and its bases declare for `scale`, a subclass's over
    its bases'. A table naming a field the config lacks, or a scale that has no budgets, is
    refused: skipped, it would leave a budget at the paper's without a word."""
    budgets: dict[str, Any] = {}
    for table in declared(type(config), "SCALE_BUDGETS"):
        for name in table:
            if name not in SCALES[1:]:
                raise UserError(
                    f"{type(config).__name__}'s SCALE_BUDGETS name the scale {name!r}; "
                    f"the scales with budgets: {', '.join(SCALES[1:])} (paper is the defaults)"
                )
        budgets |= table.get(scale, {})
    for key in budgets:
        if not has_field(config, key):
            raise UserError(
                f"{type(config).__name__}'s {scale} scale sets {key!r}, which is not one of its "
                f"fields; its {scale} keys: {', '.join(sorted(budgets))}"
            )
    return budgets


def declared(config_class: type, table: str) -> list[dict[str, Any]]:
    """The `table` (SCALE_BUDGETS, FIELD_BOUNDS) of `config_class` and of each base declaring
    one, bases first: each class lists its own fields, and merged in this order a subclass's
    entries win."""
    return [vars(cls)[table] for cls in reversed(config_class.__mro__) if table in vars(cls)]


def has_field(config: Any, key: str) -> bool:
    """Whether the dotted `key` names a field of `config` or of its nested configs."""
    for name in key.split("."):
        if not dataclasses.is_dataclass(config) or name not in {
            f.name for f in dataclasses.fields(config)
        }:
            return False
        config = getattr(config, name)
    return True


def field_bounds(config_class: type) -> FieldBounds:
    """The range of each numeric field of `config_class`, as it and its bases declare them."""
    bounds: FieldBounds = {}
    for table in declared(config_class, "FIELD_BOUNDS"):
        bounds |= table
    return bounds


def numeric_fields(config: Any, prefix: str = "") -> list[tuple[str, Bound, Any]]:
    """(dotted key, declared range, value) of every numeric field of `config` and of the configs
    nested in it, tuples of numbers included; bools, strings and None are not numeric. A field
    its class gives no range may hold any finite number."""
    bounds = field_bounds(type(config))
    found = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            found += numeric_fields(value, f"{prefix}{f.name}.")
        elif _is_number(value) or (
            isinstance(value, tuple) and value and all(_is_number(v) for v in value)
        ):
            found.append((f"{prefix}{f.name}", bounds.get(f.name, FINITE), value))
    return found


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def check_bounds(config: Any) -> None:
    """Refuse a numeric field outside the range its class declares (or any non-finite one),
    naming the field, its range and the value."""
    for key, bound, value in numeric_fields(config):
        for number in value if isinstance(value, tuple) else (value,):
            if not bound.admits(number):
                integer = isinstance(number, int)
                raise UserError(f"{key} must be {bound.describe(integer)}, got {value!r}")


def check_icvf_dataset(size: int, icvf: ICVFConfig, what: str) -> None:
    """Refuse a random dataset smaller than one ICVF batch: a phi trained on fewer transitions
    than it samples at each step learns those few states, not the task's."""
    if size < icvf.batch_size:
        raise UserError(
            f"{what} {size} is smaller than one ICVF batch ({icvf.batch_size} transitions); "
            f"give at least {icvf.batch_size}"
        )


def validate(config: RunConfig) -> None:
    """Refuse budgets and options that cannot run, or that this machine cannot hold
    (`lwail.memory`), with the reason."""
    check_bounds(config)
    if not DEVICE.fullmatch(config.device):
        raise UserError(f"unknown device {config.device!r}; valid: cpu, cuda, cuda:N")
    if isinstance(config, OffPolicyConfig):
        choose("compile", config.compile, ("auto", "on", "off"))
        choose("matmul_precision", config.matmul_precision, ("highest", "high", "medium"))
    if isinstance(config, EncoderConfig):
        choose("encoder_check", config.encoder_check, ("require", "record"))
    if (
        isinstance(config, EncoderConfig)
        and config.encoder not in ("auto", "none", "pwdice", "curl")
        and not Path(config.encoder).is_file()
    ):
        raise UserError(f"encoder file {config.encoder} does not exist (or use auto, none)")
    if isinstance(config, EncoderConfig) and config.encoder == "auto":
        check_icvf_dataset(config.random_dataset_size, config.icvf, "random_dataset_size")
    check_run(config)


def to_dict(config: Any) -> dict[str, Any]:
    return dataclasses.asdict(config)
