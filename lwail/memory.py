"""What a run, a dataset or an ICVF must at least hold in memory, estimated before any work, and
the refusal of one this machine cannot hold, with the estimate: a mistyped size ends in one line
at once, not in an allocator's traceback (or after hours, at the first large allocation).

The estimates are lower bounds (the arrays the work must allocate, at their dtypes), so a
budget that fits is never refused; what they leave out (Python objects, a library's own copies)
only makes the true need larger.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections import Counter
from collections.abc import Iterator
from typing import Any

from lwail.errors import UserError
from lwail.tasks import Task, get_task

FLOAT32, FLOAT64 = 4, 8
TRAINED_COPIES = 4
"""Copies of a trained network's parameters that exist at once: the weights, their gradients
and Adam's two moments."""
ENCODER_SECTIONS = {"icvf": "auto", "pwdice": "pwdice", "curl": "curl"}
"""Nested configs of an encoder, and the `encoder` under which a run builds their networks."""
FROZEN_SECTIONS = ("icvf", "pwdice")
"""Encoders a run holds frozen (trained before it, if at all): one copy of their weights."""
BUFFER_FIELDS = ("buffer_size", "gen_replay_buffer_capacity")


def machine_memory(device: str = "cpu") -> int:
    """Bytes of memory on `device`: this machine's RAM, or a CUDA device's own."""
    if device.startswith("cuda"):
        import torch

        if torch.cuda.is_available():
            return int(torch.cuda.get_device_properties(torch.device(device)).total_memory)
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def size_text(count: float) -> str:
    """Bytes for a reader: '21.8 TiB'."""
    units = ("B", "KiB", "MiB", "GiB", "TiB", "PiB")
    power = 0
    while count >= 1024 and power < len(units) - 1:
        count, power = count / 1024, power + 1
    return f"{count:.1f} {units[power]}"


def check_fits(what: str, parts: dict[str, int], device: str = "cpu") -> None:
    """Refuse `what` where its parts (name -> bytes) add up to more than `device` has."""
    needed, have = sum(parts.values()), machine_memory(device)
    if needed > have:
        detail = ", ".join(f"{name} {size_text(n)}" for name, n in parts.items() if n)
        where = "this machine" if not device.startswith("cuda") else device
        raise UserError(
            f"{what} would need at least {size_text(needed)} of memory ({detail}), more than "
            f"{where}'s {size_text(have)}; ask for less"
        )


def dataset_parts(task: Task, transitions: int) -> dict[str, int]:
    """A dataset of `transitions` steps as episodes hold it (float64 states, float32 actions,
    float64 rewards, two flags)."""
    per_step = FLOAT64 * task.obs_dim + FLOAT32 * task.act_dim + FLOAT64 + 2
    return {"dataset": transitions * per_step}


def icvf_parts(task: Task, transitions: int) -> dict[str, int]:
    """ICVF training on a random dataset: the episodes, their flat (s, s') arrays (float64) and
    the sampler's copies of them on the device (float32)."""
    flat = transitions * 2 * task.obs_dim
    return {
        **dataset_parts(task, transitions),
        "transitions": flat * FLOAT64,
        "sampler": flat * FLOAT32,
    }


def mlp_parameters(in_dim: int, widths: tuple[int, ...]) -> int:
    """Weights and biases of Linear layers in_dim -> widths[0] -> ... -> widths[-1] -> 1."""
    dims = (in_dim, *widths, 1)
    return sum(a * b + b for a, b in itertools.pairwise(dims))


def sections(config: Any, name: str = "") -> Iterator[tuple[str, Any]]:
    """(field name, config) of `config` ("" for itself) and of every config nested in it."""
    yield name, config
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            yield from sections(value, f.name)


def run_parts(config: Any, task: Task) -> dict[str, int]:
    """What one run of `config` allocates at least, by part: replay buffers (as many rows as the
    budget fills, each (s, a, r, s', done) in float32), the embeddings LWAIL caches beside them,
    its networks (TRAINED_COPIES of each trained one), and a batch's activations and their
    gradients. Read from the fields any method's config has (`hidden` or `net_arch`,
    `batch_size`, BUFFER_FIELDS), in the config and its nested configs; an encoder's only where
    the run uses that encoder."""
    obs, act = task.obs_dim, task.act_dim
    encoder = getattr(config, "encoder", None)
    parts: Counter[str] = Counter()
    rows = 0
    for name, section in sections(config):
        if name in ENCODER_SECTIONS and encoder != ENCODER_SECTIONS[name]:
            continue
        widths = getattr(section, "hidden", None) or getattr(section, "net_arch", None)
        if widths:
            copies = 1 if name in FROZEN_SECTIONS else TRAINED_COPIES
            parts["networks"] += copies * FLOAT32 * mlp_parameters(obs, tuple(widths))
            batch = getattr(section, "batch_size", None)
            if batch:
                parts["batches"] += 2 * FLOAT32 * batch * sum(widths)
        for field in BUFFER_FIELDS:
            capacity = getattr(section, field, None)
            if capacity:
                filled = min(capacity, config.total_steps)
                rows = max(rows, filled)
                parts["replay buffer"] += filled * (2 * obs + act + 2) * FLOAT32
    if getattr(config, "cache_embeddings", False) and encoder == "auto":
        parts["embedding cache"] += rows * 2 * config.icvf.hidden[-1] * FLOAT32
    return dict(parts)


def check_run(config: Any, seeds: int = 1) -> None:
    """Refuse a run (or `seeds` runs in one process) this machine cannot hold (`run_parts`)."""
    parts = {name: seeds * n for name, n in run_parts(config, get_task(config.task)).items()}
    runs = f"{seeds} seeds of this run" if seeds > 1 else "this run"
    check_fits(runs, parts, config.device)
