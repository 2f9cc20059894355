"""What users write, read into typed values: seed ranges, and config overrides from the command
line (`--set KEY=VALUE`) or from a suite file (TOML values), both typed by the config's
annotations so that a field reads the same from either place.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from lwail.errors import UserError

_SEED_PART = re.compile(r"^(\d+)(?:-(\d+))?$")
DEVICE = re.compile(r"cpu|cuda(:\d+)?")
"""The devices a config may name (whole): cpu, cuda (torch's current GPU) or cuda:N."""
MAX_BUDGET = 10**9
"""The largest step or dataset budget a command or config may ask for, 1000 times the paper's 1M
env steps: a mistyped 10^20 is refused before anything is written, not found at the first
evaluation (or by an integer overflow)."""
MAX_SEED = 2**31 - 1
"""The largest seed: NumPy's legacy generator (SB3's `set_random_seed`) takes seeds below 2^32,
and the runs seed more generators at offsets from it (the evaluation env's seed + 100)."""
MAX_SEEDS = 1000
"""The most seeds a range may hold: each is a run (a process's stacked TD3 learner, or a
suite's trials per row and task), and a mistyped 0-100000000 must not build a list first."""


def bounded(
    cast: type[int] | type[float],
    minimum: float,
    strict: bool,
    what: str,
    maximum: float = math.inf,
) -> Callable[[str], Any]:
    """An argparse `type`: `cast(text)`, refused unless finite, above `minimum` (or at it, when
    not `strict`) and at most `maximum`, with "expected <what>, got <text>"."""

    def parse(text: str) -> Any:
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        not_finite = isinstance(value, float) and not math.isfinite(value)  # nan passes `<`
        if not_finite or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        if value > maximum:
            raise argparse.ArgumentTypeError(f"expected {what} up to {maximum}, got {value}")
        return value

    return parse


positive_int = bounded(int, 0, True, "a positive integer")
non_negative_int = bounded(int, 0, False, "an integer >= 0")
positive_number = bounded(float, 0, True, "a finite number > 0")
non_negative_number = bounded(float, 0, False, "a finite number >= 0")
budget = bounded(int, 0, True, "a positive integer", maximum=MAX_BUDGET)
seed = bounded(int, 0, False, "a seed >= 0", maximum=MAX_SEED)


def machine_cpus() -> int:
    """The CPUs this process may run on (its affinity, which a container or `taskset` sets)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def threads(text: str) -> int:
    """An argparse type: a torch thread count, from 1 to this machine's CPUs (more threads than
    CPUs only share them, and torch's pool fails outright at some hundred thousand)."""
    count, cpus = positive_int(text), machine_cpus()
    if count > cpus:
        raise argparse.ArgumentTypeError(
            f"expected at most this machine's {cpus} CPUs, got {count}"
        )
    return count


def path_text(text: str) -> str:
    """An argparse type for a path: not empty (which would name the working directory) and
    UTF-8 (runs record their paths in JSON; a name of undecodable bytes cannot be written)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a path, got an empty one")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        shown = text.encode("utf-8", "surrogateescape")
        raise argparse.ArgumentTypeError(
            f"expected a path of UTF-8 text, got {shown!r} (rename it)"
        ) from None
    return text


def path_name(text: str) -> Path:
    """`path_text` as a Path."""
    return Path(path_text(text))


def parse_seeds(text: str) -> tuple[int, ...]:
    """'0-4' -> (0, 1, 2, 3, 4); '0,2,5' -> (0, 2, 5); '3' -> (3,); parts combine ('0-2,7').
    Seeds come out sorted, without repeats, at most MAX_SEEDS of them, each at most MAX_SEED;
    anything else is a UserError saying why."""
    ranges = []
    for part in str(text).replace(" ", "").split(","):
        match = _SEED_PART.match(part)
        if not match:
            raise UserError(
                f"bad seed range {text!r}: expected seeds >= 0 like 0-4, 0,2,5 or 3"
                + (f" (cannot read {part!r})" if "," in str(text) else "")
            )
        first, last = int(match[1]), int(match[2] if match[2] is not None else match[1])
        if last < first:
            raise UserError(f"bad seed range {text!r}: {part} runs backwards")
        if last > MAX_SEED:
            raise UserError(f"bad seed range {text!r}: seeds go up to {MAX_SEED}, got {last}")
        ranges.append((first, last))
    # counted before any list is built: a range's length is known from its ends
    count = sum(last - first + 1 for first, last in ranges)
    if count > MAX_SEEDS:
        raise UserError(
            f"bad seed range {text!r}: {count} seeds, each a run; at most {MAX_SEEDS} at once"
        )
    return tuple(sorted({s for first, last in ranges for s in range(first, last + 1)}))


def seed_range(text: str) -> tuple[int, ...]:
    """`parse_seeds` as an argparse type (`--seeds 0-4`)."""
    try:
        return parse_seeds(text)
    except UserError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def device(text: str) -> str:
    """An argparse type: cpu, cuda, cuda:N or auto; whether torch sees the device is checked
    when the command runs (`resolve_device`)."""
    if text != "auto" and not DEVICE.fullmatch(text):
        raise argparse.ArgumentTypeError(f"expected cpu, cuda, cuda:N or auto, got {text!r}")
    return text


def resolve_device(name: str) -> str:
    """The device a run records for `--device name`: auto is cuda when torch sees a GPU, else
    cpu; a cuda device torch does not see is a UserError."""
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return name
    if not torch.cuda.is_available():
        raise UserError(f"--device {name} asked, but torch sees no CUDA device here; use cpu")
    count = torch.cuda.device_count()
    if int(name.partition(":")[2] or 0) >= count:
        raise UserError(
            f"--device {name} asked, but torch sees {count} CUDA device(s), "
            f"cuda:0 to cuda:{count - 1}"
        )
    return name


def field_hint(config: Any, key: str) -> Any:
    """The type annotation of `key` (dotted for nested configs) in the dataclass `config`."""
    target: Any = config
    hint: Any = None
    for name in key.split("."):
        if not dataclasses.is_dataclass(target):
            raise UserError(f"config field {key!r}: {name!r} is inside a plain value")
        hints = typing.get_type_hints(type(target))
        if name not in hints:
            raise UserError(f"unknown config field {key!r}; valid: {', '.join(sorted(hints))}")
        target, hint = getattr(target, name), hints[name]
    return hint


def parse_set(items: list[str], config: Any) -> dict[str, Any]:
    """`KEY=VALUE` strings -> overrides of `config`'s fields, typed by their annotations."""
    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise UserError(f"--set takes KEY=VALUE, got {item!r}")
        overrides[key] = parse_value(key, text, field_hint(config, key))
    return overrides


def parse_value(key: str, text: str, hint: Any, where: str = "--set") -> Any:
    """Read `text` as a value of type `hint` (int, float, bool, str, tuple[int, ...], Literal,
    or X | None, where 'none', 'null' and 'all' read as None)."""
    origin, options = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if text.lower() in ("none", "null", "all"):
            return None
        return parse_value(key, text, _not_none(options), where)
    if origin is typing.Literal:
        if text not in options:
            raise UserError(f"{where} {key}: {text!r} is not one of {', '.join(map(str, options))}")
        return text
    try:
        if hint is bool:
            return {"true": True, "false": False}[text.lower()]
        if hint in (int, float, str):
            return hint(text)
        if origin is tuple:
            return tuple(int(x) for x in text.strip("()[]").split(",") if x.strip())
    except (KeyError, ValueError):
        raise UserError(f"{where} {key}: cannot read {text!r} as {hint}") from None
    raise UserError(f"{where} {key}: fields of type {hint} cannot be set from the command line")


def typed_overrides(values: Mapping[str, Any], config: Any, where: str) -> dict[str, Any]:
    """Already-typed values (a suite file's `options` table) -> overrides of `config`'s fields.

    Nested tables become dotted keys (`critic = {lr = 1e-3}` is `critic.lr`). A string is read
    as `parse_value` reads `--set` text (so `num_trajectories = "all"` is None, a Literal is
    checked); other values must already have the field's type (an int is a float, a list of
    ints a tuple). `where` names the file and row in errors."""
    overrides: dict[str, Any] = {}
    for key, value in _flatten(values).items():
        try:
            hint = field_hint(config, key)
        except UserError as exc:
            raise UserError(f"{where}: {exc}") from None
        overrides[key] = _typed(key, value, hint, where)
    return overrides


def _flatten(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _not_none(options: tuple[Any, ...]) -> Any:
    return next(o for o in options if o is not type(None))


def _typed(key: str, value: Any, hint: Any, where: str) -> Any:
    if isinstance(value, str):
        return parse_value(key, value, hint, where)
    origin, options = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return _typed(key, value, _not_none(options), where)
    if hint is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if hint is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if hint is bool and isinstance(value, bool):
        return value
    if (
        origin is tuple
        and isinstance(value, list)
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        return tuple(value)
    raise UserError(f"{where}: {key} = {value!r} is not a {getattr(hint, '__name__', hint)}")
