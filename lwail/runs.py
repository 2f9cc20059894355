"""A run's folder: its config, evaluation curve, training log and status, written atomically.

Layout of `<out>/`:
  config.json    the method, its labels (suite, row), the resolved config, machine, commit
  curve.csv      one row per evaluation (step, return, normalized_score, ..., pseudo_reward)
  train.csv      training losses, one row per logging interval
  status.json    {"status": "running" | "complete" | "failed", "reason", "wall_time_s", ...}
A reader treats a run as finished only when status.json says "complete".
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import subprocess
import time
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from torch import Tensor

from lwail.errors import UserError
from lwail.io import write_json, write_text
from lwail.paths import PROJECT_ROOT


class TrainingDiverged(RuntimeError):
    """A loss, reward or observation became NaN or inf; the run stops with the reason."""


def check_finite(info: dict[str, float], where: str) -> None:
    for key, value in info.items():
        if not math.isfinite(value):
            raise TrainingDiverged(f"{key} became {value} at {where}")


def _git(*args: str) -> str:
    out = subprocess.run(
        ["git", *args], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=5
    )
    return out.stdout.strip()


def git_commit() -> str:
    """The project's short commit, '-dirty' if tracked files changed; 'unknown' outside git."""
    try:
        commit = _git("rev-parse", "--short", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (commit or "unknown") + ("-dirty" if dirty else "")


def machine() -> dict[str, Any]:
    import torch

    return {
        "host": platform.node(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "niceness": os.nice(0),  # a run at 15 (Ray's default for workers) starves beside others
        "cuda": torch.cuda.get_device_name() if torch.cuda.is_available() else None,
    }


def default_run_dir(scale: str, method: str, task: str, seed: int) -> Path:
    return PROJECT_ROOT / "results" / scale / method / task / f"seed{seed}"


def _csv(rows: list[dict[str, Any]]) -> str:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def read_status(out: Path) -> dict[str, Any] | None:
    try:
        return json.loads((out / "status.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None


class Run:
    """Owns a run folder. Nothing is written until `start`, so a run whose set-up fails on bad
    input (a missing dataset, a wrong encoder) leaves no folder behind; `finish` or `fail` end
    it."""

    def __init__(
        self,
        out: Path,
        method: str,
        config: dict[str, Any],
        force: bool = False,
        labels: dict[str, Any] | None = None,
    ):
        """`labels` (e.g. {"suite": "table5", "row": "PW-DICE"}) are recorded in config.json
        for the report to group by."""
        status = read_status(out)
        if status and status.get("status") == "complete" and not force:
            raise UserError(f"{out} already holds a complete run; pass --force or another --out")
        self.out, self.method, self.config = out, method, config
        self.labels = labels or {}
        self.started = False
        self.start = time.time()
        self.curve: list[dict[str, Any]] = []
        self.train: list[dict[str, Any]] = []

    def record_config(self, config: dict[str, Any]) -> None:
        """Replace the config to record, before `begin`: for methods that resolve defaults at
        run time (imitation's tuned values for the task)."""
        if self.started:
            raise RuntimeError("record_config must come before begin")
        self.config = config

    def begin(self) -> None:
        """Create the folder, clear a previous attempt's curve, write config and status."""
        self.out.mkdir(parents=True, exist_ok=True)
        for stale in ("curve.csv", "train.csv"):
            (self.out / stale).unlink(missing_ok=True)
        write_json(
            self.out / "config.json",
            {
                "method": self.method,
                "labels": self.labels,
                "config": self.config,
                "machine": machine(),
                "commit": git_commit(),
            },
        )
        self.started = True
        self.start = time.time()
        self._status("running")

    @property
    def wall_time(self) -> float:
        return time.time() - self.start

    def _status(self, status: str, **extra: Any) -> None:
        write_json(
            self.out / "status.json",
            {"status": status, "wall_time_s": round(self.wall_time, 1), **extra},
        )

    def log_eval(self, row: dict[str, Any]) -> None:
        self.curve.append({**row, "wall_time_s": round(self.wall_time, 1)})
        write_text(self.out / "curve.csv", _csv(self.curve))
        if self.train:
            write_text(self.out / "train.csv", _csv(self.train))

    def log_train(self, row: dict[str, Any]) -> None:
        self.train.append(row)

    def finish(self, **summary: Any) -> None:
        if self.train:
            write_text(self.out / "train.csv", _csv(self.train))
        self._status("complete", **summary)

    def fail(self, reason: str) -> None:
        if not self.started:
            return
        if self.train:
            write_text(self.out / "train.csv", _csv(self.train))
        self._status("failed", reason=reason)


TRAIN_LOG_EVERY = 1000
"""Env steps between rows of train.csv."""


def mean(values: Sequence[float | Tensor]) -> float:
    """The mean of floats, or of 0-d tensors (stacked on their device: one transfer)."""
    if isinstance(values[0], float | int):
        return float(np.mean(values))
    import torch  # only where tensors already are: the report reads runs without torch

    return torch.stack(list(values)).double().mean().item()  # type: ignore[arg-type]


class TrainStats:
    """Per-update stats and finished episodes' returns, averaged into one train.csv row every
    `every` env steps; a non-finite mean stops the run (`what` names the update)."""

    def __init__(self, run: Run, what: str, every: int = TRAIN_LOG_EVERY) -> None:
        self.run, self.what, self.every = run, what, every
        self.means: dict[str, list[float | Tensor]] = defaultdict(list)
        self.episode_returns: list[float] = []

    def add(self, info: Mapping[str, float | Tensor]) -> None:
        """One update's stats: floats, or 0-d tensors left on their device until the row."""
        for key, value in info.items():
            self.means[key].append(value)

    def episode(self, episode_return: float) -> None:
        self.episode_returns.append(episode_return)

    def step(self, step: int) -> None:
        """After env step `step`: write the row if one is due."""
        if step % self.every or not self.means:
            return
        row = {key: mean(values) for key, values in self.means.items()}
        check_finite(row, f"{self.what} before step {step}")
        if self.episode_returns:
            row["train/episode_return"] = float(np.mean(self.episode_returns))
        self.run.log_train({"step": step, **row})
        self.means.clear()
        self.episode_returns.clear()
