"""Typed run configs with the paper's defaults, and the scales that shrink their budgets.

A scale changes budgets (steps, evaluation episodes, pretraining lengths), never the algorithm:
`paper` is the config's defaults, `quick` what a 2-core machine finishes in about an hour,
`demo` what `make demo` trains in a few minutes (learning starts, far from the paper's scores).
`smoke` is for tests: it also shortens the warm-up and the critic schedule so that every phase
of the loop runs within seconds. It exercises code paths and learns nothing.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from lwail.errors import UserError, choose
from lwail.memory import check_run
from lwail.parsing import DEVICE, MAX_BUDGET, MAX_SEED
from lwail.rl.contrastive import CURLConfig, PWDICEConfig
from lwail.rl.critic import InputForm
from lwail.rl.icvf import ICVFConfig
from lwail.rl.td3 import TD3Config

Scale = Literal["paper", "quick", "demo", "smoke"]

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


@dataclass(frozen=True)
class CriticConfig:
    """The Wasserstein critic f and its schedule (Table 3; docs/algorithm.md, step 2)."""

    hidden: tuple[int, ...] = (64, 64)
    lr: float = 1e-3
    gp_coef: float = 10.0
    update_every: int = 4000
    """Env steps between critic updates; each uses exactly the pairs gathered since the last."""
    update_steps: int = 40
    """Full-batch Adam steps per update (the release: 30)."""
    pretrain_steps: int = 2500
    """Full-batch steps on the first (random-action) transitions before RL starts."""
    input_form: InputForm = "concat"
    """'concat': (phi(s), phi(s')), the paper; 'difference': (phi(s), phi(s') - phi(s)), the
    release's main runs."""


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
    """torch.compile of the TD3 update (`lwail.rl.learner.compile_mode`): 'auto' compiles runs of
    at least COMPILE_MIN_UPDATES updates, where its start-up is repaid."""
    matmul_precision: Literal["highest", "high", "medium"] = "highest"
    """float32 matmuls of the loop (torch.set_float32_matmul_precision): 'highest' is full
    float32, the paper's; 'high' uses TF32 on GPUs that have it; 'medium' also rounds the
    products to bfloat16 (float32 sums) on CPUs with AMX or AVX512-BF16, about 3x faster
    256-wide matmuls. Opt-in: results then differ beyond float tolerance (`make bench`)."""


@dataclass(frozen=True)
class EncoderConfig:
    """The state embedding a critic or discriminator sees: LWAIL's, and the baselines' that
    run on it (Tables 7 and 8)."""

    encoder: str = "auto"
    """'auto': the task's ICVF phi at the run's ICVF budget, cached, bundled or (short budgets
    only) trained now (`lwail.rl.encoders`); 'none': raw states; 'pwdice', 'curl': Table 5's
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


@dataclass(frozen=True)
class LWAILConfig(OffPolicyConfig, EncoderConfig):
    """LWAIL (Algorithm 1): ICVF embedding, Wasserstein critic, sigmoid pseudo-reward, TD3."""

    critic: CriticConfig = field(default_factory=CriticConfig)
    cache_embeddings: bool = True
    """Keep phi(s), phi(s') of every stored transition (frozen encoders; 2 x 256 floats per
    transition) so that a replay batch is scored without re-encoding it."""


SCALES: dict[str, dict[str, Any]] = {
    "paper": {},
    "quick": {"total_steps": 200_000, "pwdice.epochs": 20},
    "demo": {
        "total_steps": 30_000,
        "eval_every": 3_000,
        "eval_episodes": 5,
        "icvf_steps": 2_000,
        "random_dataset_size": 50_000,
        "pwdice.epochs": 1,
        "n_batches": 5_000,
        "encoder_check": "record",  # a 2000-step ICVF: not a trained embedding, and said so
    },
    "smoke": {
        "encoder_check": "record",
        "total_steps": 1500,
        "eval_every": 500,
        "eval_episodes": 2,
        "start_steps": 500,
        "learning_starts": 500,
        "critic.update_every": 500,
        "critic.pretrain_steps": 20,
        "icvf_steps": 100,
        "pwdice.epochs": 1,
        "random_dataset_size": 3000,
        "critic_starts": 500,
        "ppo.n_envs": 2,
        "ppo.rollout_steps": 250,
        "ppo.batch_size": 50,
        "ppo.n_epochs": 2,
        "demo_batch_size": 32,
        "gen_replay_buffer_capacity": 250,
        "n_disc_updates_per_round": 2,
        "batch_size": 16,
        "n_batches": 200,
        "log_every": 100,
        "critic.batch_size": 32,
        "critic.steps": 2,
        "critic.warmup_steps": 5,
        "critic.warmup_rollouts": 1,
        "freeze_obs_norm_after": 2,
    },
}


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
    choose("scale", scale, tuple(SCALES))
    # a scale lists the budgets of every method; this config takes those it has
    budgets = {k: v for k, v in SCALES[scale].items() if has_field(config, k)}
    return with_overrides(config, {**budgets, "scale": scale})


def has_field(config: Any, key: str) -> bool:
    """Whether the dotted `key` names a field of `config` or of its nested configs."""
    for name in key.split("."):
        if not dataclasses.is_dataclass(config) or name not in {
            f.name for f in dataclasses.fields(config)
        }:
            return False
        config = getattr(config, name)
    return True


@dataclass(frozen=True)
class Bound:
    """The values a numeric config field may take: finite numbers from `low` to `high`, each
    end included unless `open_low` / `open_high` says otherwise."""

    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False

    def admits(self, value: float) -> bool:
        if isinstance(value, float) and not math.isfinite(value):
            return False
        above = value > self.low if self.open_low else value >= self.low
        below = value < self.high if self.open_high else value <= self.high
        return above and below

    def describe(self, integer: bool) -> str:
        """E.g. 'a positive integer', 'a number in (0, 1]', for the error message."""
        kind = "an integer" if integer else "a number"
        if self.high < math.inf:
            low, high = "(["[not self.open_low], ")]"[not self.open_high]
            return f"{kind} in {low}{_number(self.low)}, {_number(self.high)}{high}"
        if self.low == -math.inf:
            return "a finite number"
        if self.low == 0 and self.open_low:
            return "a positive integer" if integer else "a finite number > 0"
        return f"{kind} {'>' if self.open_low else '>='} {_number(self.low)}"


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


POSITIVE = Bound(0, open_low=True)
NON_NEGATIVE = Bound(0)
DISCOUNT = Bound(0, 1, open_low=True)
PROBABILITY = Bound(0, 1)
BUDGET = Bound(1, MAX_BUDGET)

FIELD_BOUNDS: dict[str, Bound] = {
    # a buffer past the largest budget is never filled: a mistyped size is refused, not capped
    **dict.fromkeys(
        ("total_steps", "icvf_steps", "random_dataset_size", "buffer_size",
         "gen_replay_buffer_capacity"),
        BUDGET,
    ),
    "seed": Bound(0, MAX_SEED),
    # sizes, counts, schedules (a tuple field's bound holds for each of its entries)
    **dict.fromkeys(
        (
            "eval_every", "eval_episodes", "subsample", "num_trajectories", "trajectory_pool",
            "learning_starts", "critic_starts", "batch_size", "demo_batch_size",
            "policy_delay", "update_every", "steps",
            "warmup_steps", "n_disc_updates_per_round", "n_epochs", "n_batches", "epochs",
            "n_envs", "rollout_steps", "log_every", "ensemble", "dim", "hidden", "net_arch",
        ),
        POSITIVE,
    ),
    **dict.fromkeys(
        (
            "start_steps", "pretrain_steps", "update_steps", "warmup_rollouts",
            "freeze_obs_norm_after",
        ),
        NON_NEGATIVE,
    ),
    # rates, scales and coefficients
    **dict.fromkeys(("lr", "actor_lr", "critic_lr", "learning_rate", "temperature_lr"), POSITIVE),
    **dict.fromkeys(
        ("temperature", "initial_temperature", "chi2_alpha", "alpha", "beta", "clip_range",
         "max_grad_norm", "grad_clip"),
        POSITIVE,
    ),
    **dict.fromkeys(
        ("policy_noise", "noise_clip", "exploration_noise", "noise_std", "gp_coef", "ent_coef",
         "vf_coef", "ent_weight", "l2_weight"),
        NON_NEGATIVE,
    ),
    **dict.fromkeys(("gamma", "tau", "key_tau"), DISCOUNT),
    **dict.fromkeys(
        ("gae_lambda", "p_current_goal", "p_trajectory_goal", "p_random_goal", "p_same_goal"),
        PROBABILITY,
    ),
    "expectile": Bound(0, 1, open_low=True, open_high=True),
    "expert_fraction": Bound(0, 1, open_high=True),
    **dict.fromkeys(("log_std_bounds", "target_entropy"), Bound()),
}  # fmt: skip
"""The range of every numeric config field of every method, by field name wherever it sits
(`td3.gamma` and `ppo.gamma` alike); tests/test_bad_input.py checks that none is missing."""


def numeric_fields(config: Any, prefix: str = "") -> list[tuple[str, str, Any]]:
    """(dotted key, field name, value) of every numeric field of `config` and of the configs
    nested in it, tuples of numbers included; bools, strings and None are not numeric."""
    found = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            found += numeric_fields(value, f"{prefix}{f.name}.")
        elif _is_number(value) or (
            isinstance(value, tuple) and value and all(_is_number(v) for v in value)
        ):
            found.append((f"{prefix}{f.name}", f.name, value))
    return found


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def check_bounds(config: Any) -> None:
    """Refuse a numeric field outside its FIELD_BOUNDS range (or any non-finite one), naming the
    field, its range and the value."""
    for key, name, value in numeric_fields(config):
        bound = FIELD_BOUNDS.get(name, Bound())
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
