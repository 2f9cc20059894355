"""A run's folder: its config, evaluation curve, training log and status, written atomically.

Layout of `<out>/`:
  config.json    the method, its labels (suite, row), the resolved config, machine, commit
  curve.csv      one row per evaluation (step, return, normalized_score, ..., pseudo_reward)
  train.csv      training losses, one row per logging interval
  status.json    {"status": "running" | "complete" | "failed", "reason", "wall_time_s", "pid",
                 "host", "heartbeat" (rewritten at every evaluation), ...}
  checkpoint.pt  the off-policy loop's, IQ-Learn's and GAIL/AIRL's state at the last
                 evaluation, until the run completes (`lwail.checkpoint`)
  .lock          the writer's lock (`lwail.lock`)
  error.log      the traceback of a run that diverged or filled the disk (`lwail.methods.stop`)
  events.out.tfevents.*  TensorBoard's copy of curve.csv (as eval/<column>) and train.csv (its
                 keys), appended as the rows come, and the config as its hyperparameters;
                 a resumed run adds a file that hides what the interrupted one wrote after its
                 checkpoint (`Run.events`)
  wandb/         with `--track` (`tracking`): the Weights & Biases runs of this folder, offline
                 until `wandb sync` uploads them
A reader treats a run as finished only when status.json says "complete"; one that says
"running" while no process holds its lock was interrupted (`run_state`).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import numbers
import os
import platform
import re
import shutil
import subprocess
import time
import types
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from torch import Tensor
    from torch.utils.tensorboard import SummaryWriter
    from wandb.sdk.wandb_run import Run as WandbRun

from lwail.checkpoint import CHECKPOINT, check_checkpoint
from lwail.errors import UserError
from lwail.io import write_json, write_text
from lwail.lock import FolderLock, holder
from lwail.paths import PACKAGE_DIR


class TrainingDiverged(RuntimeError):
    """A loss, reward or observation became NaN or inf by env step `step`; `what` says which
    (e.g. 'td3/critic_loss is nan (TD3 update)'). The run stops with it as its reason."""

    def __init__(self, step: int, what: str) -> None:
        super().__init__(step, what)  # both in args: it pickles (Ray) and unpickles as made
        self.step, self.what = step, what

    def __str__(self) -> str:
        return f"at step {self.step}: {self.what}"


def check_finite(info: Mapping[str, float], step: int, where: str) -> None:
    """Raise TrainingDiverged on the first NaN or inf of `info`, the stats of `where` (e.g.
    'TD3 update', 'evaluation') at env step `step`."""
    for key, value in info.items():
        if not math.isfinite(value):
            raise TrainingDiverged(step, f"{key} is {value} ({where})")


def source_git(*args: str) -> str:
    """`git ARGS` in the clone the package runs from; '' for an installed wheel (whose folder
    may sit inside some other repository) or where git fails."""
    checkout = PACKAGE_DIR.parent
    if not (checkout / ".git").exists():
        return ""
    try:
        done = subprocess.run(
            ["git", *args], cwd=checkout, capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return done.stdout.strip()


def git_commit() -> str:
    """The project's short commit, '-dirty' if tracked files changed; 'unknown' outside git."""
    commit = source_git("rev-parse", "--short", "HEAD")
    dirty = source_git("status", "--porcelain", "--untracked-files=no")
    return (commit or "unknown") + ("-dirty" if dirty else "")


LIBRARIES = ("gymnasium", "mujoco", "minari", "stable-baselines3", "imitation", "ray", "numpy")
"""The libraries whose versions a run records beside torch's (what its numbers depend on)."""


def library_versions() -> dict[str, str | None]:
    """Installed versions of LIBRARIES; None for one that is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    versions: dict[str, str | None] = {}
    for name in LIBRARIES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return versions


def machine() -> dict[str, Any]:
    import torch

    return {
        "host": platform.node(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        # float kernels, and so a run's last bits, differ between CPU models
        "cpu": cpu_model(),
        "cpu_simd": cpu_simd(),
        "torch": torch.__version__,
        "libraries": library_versions(),
        "threads": torch.get_num_threads(),
        "niceness": os.nice(0),  # a run at 15 (Ray's default for workers) starves beside others
        "cuda": torch.cuda.get_device_name() if torch.cuda.is_available() else None,
    }


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo; else what `platform` knows)."""
    return cpuinfo("model name") or platform.processor() or platform.machine()


def cpuinfo(field: str) -> str:
    """The first CPU's `field` in Linux's /proc/cpuinfo; "" where there is none."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(field):
                return line.partition(":")[2].strip()
    return ""


SIMD_FLAG = re.compile(r"avx|fma|sse|amx|f16c")


def cpu_simd() -> str:
    """The CPU's vector extensions (its /proc/cpuinfo flags): the kernels that numpy, torch and
    MuJoCo dispatch to, which a model name alone ("AMD EPYC" in a VM) does not tell."""
    return " ".join(sorted(f for f in cpuinfo("flags").split() if SIMD_FLAG.match(f)))


def default_run_dir(scale: str, method: str, task: str, seed: int) -> Path:
    return Path("results") / scale / method / task / f"seed{seed}"


def _csv(rows: list[dict[str, Any]]) -> str:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


STAGED, OLD = ".new", ".old"
"""Suffixes of a `--force` rerun's folder beside the old run, and of the old run being swapped
out."""
EVENTS = "events.out.tfevents.*"
"""TensorBoard's event files, as its SummaryWriter names them."""

EvaluationListener = Callable[[dict[str, float]], None]
_evaluation_listener: ContextVar[EvaluationListener | None] = ContextVar(
    "evaluation_listener", default=None
)


@contextmanager
def reporting_evaluations(listener: EvaluationListener) -> Iterator[None]:
    """Hand `listener` the numbers of every evaluation a run logs in this context (this thread),
    as it is logged: a Tune trial reports each one to Tune
    (`lwail.experiments.runner.ray_trainable`)."""
    token = _evaluation_listener.set(listener)
    try:
        yield
    finally:
        _evaluation_listener.reset(token)


@dataclass(frozen=True)
class Tracking:
    """Where `--track` sends the runs: a Weights & Biases project, in `mode` 'offline' (files in
    the run folder, for `wandb sync`) or 'online'."""

    project: str
    mode: str

    def start(self, out: Path, name: str, config: dict[str, Any]) -> WandbRun:
        """A Weights & Biases run of the run folder `out`, its files under `out/wandb`."""
        return import_wandb().init(
            project=self.project,
            mode=self.mode,
            dir=str(out),
            name=name,
            config=config,
            reinit="create_new",  # the seeds `lwail train --seeds` trains at once: a run each
        )


_tracking: ContextVar[Tracking | None] = ContextVar("tracking", default=None)

WANDB_MISSING = (
    "--track needs Weights & Biases, not installed here: pip install 'wandb>=0.19.10' "
    "(lwail runs without it)"
)


@contextmanager
def tracking(to: Tracking) -> Iterator[None]:
    """Send every run that begins in this context (this thread) to Weights & Biases as well:
    its config, then each row its CSVs get."""
    token = _tracking.set(to)
    try:
        yield
    finally:
        _tracking.reset(token)


def import_wandb() -> types.ModuleType:
    """The `wandb` module; a UserError where it is not installed (it is no dependency)."""
    try:
        import wandb
    except ModuleNotFoundError as missing:
        if missing.name != "wandb":
            raise
        raise UserError(WANDB_MISSING) from None
    return wandb


def flat_config(config: Mapping[str, Any], prefix: str = "") -> dict[str, str | int | float]:
    """A config's leaves under dotted keys (`critic.lr`), what hyperparameter tables show:
    numbers, strings and booleans as they are, anything else (None, lists) as its JSON."""
    flat: dict[str, str | int | float] = {}
    for key, value in config.items():
        if isinstance(value, Mapping):
            flat |= flat_config(value, f"{prefix}{key}.")
        elif isinstance(value, str | int | float):  # bool is an int
            flat[f"{prefix}{key}"] = value
        else:
            flat[f"{prefix}{key}"] = json.dumps(value, default=str)
    return flat


HPARAM_METRICS = ("eval/normalized_score", "eval/return")
"""The scalars TensorBoard's HPARAMS tab sets beside each run's hyperparameters."""


def row_numbers(row: Mapping[str, Any]) -> dict[str, float]:
    """A curve or train row's numbers but its step and wall time, as floats."""
    return {
        key: float(value)
        for key, value in row.items()
        if key not in ("step", "wall_time_s")
        and isinstance(value, numbers.Real)
        and not isinstance(value, bool)
    }


STATUSES = ("running", "complete", "failed")


def read_status(out: Path) -> dict[str, Any] | None:
    """status.json's content; None where it is missing, unreadable or not a run's status."""
    try:
        status = json.loads((out / "status.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(status, dict) or status.get("status") not in STATUSES:
        return None
    return status


def run_state(out: Path) -> str | None:
    """status.json's status, or `interrupted` where it says `running` but no process holds the
    folder's lock (killed, crashed, its machine lost): the same command resumes such a run.
    None without a readable status.json."""
    status = (read_status(out) or {}).get("status")
    if status == "running" and holder(out) is None:
        return "interrupted"
    return status


RUN_FILES = ("config.json", "status.json", "curve.csv", "train.csv", CHECKPOINT, "error.log")
"""The files a run writes (its events files aside): a folder holding any of them holds a run."""


def is_run_folder(out: Path) -> bool:
    return any((out / name).is_file() for name in RUN_FILES) or any(out.glob(EVENTS))


def beside(out: Path, suffix: str) -> Path:
    return out.with_name(out.name + suffix)


def _as_json(value: Any) -> Any:
    """`value` as config.json would read back (tuples as lists, paths as strings)."""
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def _differences(recorded: Any, ours: Any, key: str = "") -> list[str]:
    """The dotted keys where two JSON values differ, with both values."""
    if isinstance(recorded, dict) and isinstance(ours, dict):
        keys = sorted(set(recorded) | set(ours))
        return [d for k in keys for d in _differences(recorded.get(k), ours.get(k), f"{key}{k}.")]
    return [] if recorded == ours else [f"{key.rstrip('.')} {recorded!r} -> {ours!r}"]


def finish_swap(out: Path) -> None:
    """Complete a `--force` swap (`Run.finish`) that a crash cut short: the staged run, complete,
    takes `out`'s place if the old one was already moved aside; the old one is deleted."""
    old = beside(out, OLD)
    if not old.is_dir() or holder(old) is not None:  # none, or its swap is under way
        return
    staged = beside(out, STAGED)
    if not out.exists() and (read_status(staged) or {}).get("status") == "complete":
        os.rename(staged, out)
    if out.exists():
        shutil.rmtree(old)


class Run:
    """Owns a run folder. Nothing is written until `begin` (but for completing a `--force` swap
    that a crash cut short, `finish_swap`), so a run whose set-up fails on bad input (a missing
    dataset, a wrong encoder) leaves no folder behind; `finish` or `fail` end it.

    One writer per folder: `begin` takes the folder's lock (`lwail.lock`), then checks that the
    folder is free, `finish` and `fail` release it; a folder in use, a complete run and run
    files whose status.json cannot be read are refused (the latter two but with `force`). A
    folder whose unfinished run (not `complete`) left a checkpoint resumes from it if the
    checkpoint is of the same method and config (`begin` says so) and is refused if not.
    `force` starts over, in a folder beside the old run (`<out>.new`) that takes the old one's
    place only when it completes: a failing rerun leaves the old run as it was.
    """

    def __init__(
        self,
        out: Path,
        method: str,
        config: dict[str, Any],
        force: bool = False,
        labels: dict[str, Any] | None = None,
        keep_checkpoint: bool = False,
    ):
        """`labels` (e.g. {"suite": "table5", "row": "PW-DICE"}) are recorded in config.json
        for the report to group by. `keep_checkpoint`: leave checkpoint.pt in the folder when
        the run completes."""
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise UserError(f"{out} is a file; --out names a run folder")
        in_use = holder(out)
        if in_use is not None:
            raise UserError(
                f"{out} is in use by {in_use} (one run writes a folder at a time); wait for "
                "it, or pass another --out"
            )
        finish_swap(out)
        self.target = out
        """Where the run ends up; `out` is where it writes, `<target>.new` when it replaces
        another run (`force`)."""
        self.force = force
        # Refused before the method's set-up work; `begin` checks again under the lock.
        self.staged = self._replaces_a_run()
        self.out = beside(out, STAGED) if self.staged else out
        self.method, self.config = method, config
        self.labels = labels or {}
        self.keep_checkpoint = keep_checkpoint
        self.lock = FolderLock(out)
        self.started = False
        self.start = time.time()
        self.curve: list[dict[str, Any]] = []
        self.train: list[dict[str, Any]] = []
        self.resumed_at: list[int] = []
        self._events: SummaryWriter | None = None
        self._tracked: WandbRun | None = None

    def _replaces_a_run(self) -> bool:
        """Whether the run goes beside another run that it replaces when it completes
        (`force`); a UserError where the folder may not be written: it holds something other
        than a run, a complete run (without `force`), or run files whose status cannot be read
        (without `force`: what they hold is unknown, so they are never wiped)."""
        out = self.target
        if not out.is_dir():
            return False
        if not is_run_folder(out):
            if any(not p.name.startswith(".") for p in out.iterdir()):
                raise UserError(
                    f"{out} is not empty and holds no run (no config.json or status.json); "
                    "pass a new or empty folder as --out"
                )
            return False
        if self.force:
            return True
        status = read_status(out)
        if status is None:
            raise UserError(
                f"{out} holds run files but its status.json is missing or unreadable; pass "
                "--force to replace that run, or another --out"
            )
        if status["status"] == "complete":
            raise UserError(f"{out} already holds a complete run; pass --force or another --out")
        return False

    def record_config(self, config: dict[str, Any]) -> None:
        """Add to the config to record, before `begin`: for methods that resolve defaults at
        run time (imitation's tuned values for the task); what it held (the expert data's and
        encoder's provenance) stays unless `config` sets it."""
        if self.started:
            raise RuntimeError("record_config must come before begin")
        self.config = {**self.config, **config}

    def begin(self, resumable: bool = False) -> bool:
        """Take the folder's lock, check under it that the folder is free (`_replaces_a_run`),
        then resume or start: True if the folder holds a checkpoint of
        this method and config and the caller can resume from it (`resumable`), which it then
        loads (`lwail.checkpoint`); else clear a previous attempt's files and write
        config.json. A checkpoint of another method or config is refused."""
        tracked_to = _tracking.get()
        if tracked_to is not None:
            import_wandb()  # a missing wandb is refused before anything is written
        self.target.mkdir(parents=True, exist_ok=True)
        self.lock.acquire()
        try:
            # Under the lock, atomic with taking it: another writer may have started or
            # completed a run here since this Run was made.
            self.staged = self._replaces_a_run()
            self.out = beside(self.target, STAGED) if self.staged else self.target
            if self.staged:
                shutil.rmtree(self.out, ignore_errors=True)  # an earlier forced attempt's
                self.out.mkdir()
            resuming = self._check_checkpoint() and resumable
        except BaseException:
            self.lock.release()
            raise
        if not resuming:
            for stale in ("curve.csv", "train.csv", CHECKPOINT):
                (self.out / stale).unlink(missing_ok=True)
            for stale_events in self.out.glob(EVENTS):
                stale_events.unlink()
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
            self._log_hparams()
        if tracked_to is not None:
            name = f"{self.method} {self.config.get('task')} seed{self.config.get('seed')}"
            try:
                self._tracked = tracked_to.start(self.out, name, self.hparams())
            except BaseException:
                self.release()
                raise
        self.started = True
        self.start = time.time()
        self._status("running")
        return resuming

    def hparams(self) -> dict[str, str | int | float]:
        """The method, its labels and its config, flattened: the run's hyperparameters."""
        return flat_config({"method": self.method, "labels": self.labels, **self.config})

    def _log_hparams(self) -> None:
        """The hyperparameters into the run's own events file (`add_hparams` would write them to
        a folder of their own), with HPARAM_METRICS as the metrics to show beside them."""
        from torch.utils.tensorboard.summary import hparams

        summaries = hparams(self.hparams(), dict.fromkeys(HPARAM_METRICS, 0.0))
        for summary in summaries:
            self.events().file_writer.add_summary(summary)
        self.events().flush()

    def _check_checkpoint(self) -> bool:
        """Whether the folder holds a checkpoint; a UserError if it is another run's."""
        if not (self.out / CHECKPOINT).is_file():
            return False
        try:
            recorded = json.loads((self.out / "config.json").read_text())
        except (OSError, json.JSONDecodeError):
            recorded = {}
        ours = _as_json({"method": self.method, "config": self.config})
        theirs = {"method": recorded.get("method"), "config": recorded.get("config")}
        differences = _differences(theirs, ours)
        if differences:
            raise UserError(
                f"{self.out} holds an unfinished run of another config "
                f"({'; '.join(differences[:3])}); pass --force to start over, or another --out"
            )
        # config.json alone does not say whose the checkpoint is (one copied in from another
        # folder): its own identity must be this run's, before anything is written
        check_checkpoint(self)
        return True

    @property
    def wall_time(self) -> float:
        return time.time() - self.start

    def _status(self, status: str, **extra: Any) -> None:
        resumed = {"resumed_at_steps": self.resumed_at} if self.resumed_at else {}
        write_json(
            self.out / "status.json",
            {
                "status": status,
                "wall_time_s": round(self.wall_time, 1),
                "pid": os.getpid(),
                "host": platform.node(),
                "heartbeat": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                **resumed,
                **extra,
            },
        )

    def events(self) -> SummaryWriter:
        """The run's TensorBoard writer, opened with the first row it gets. A resumed run's
        writes a new events file whose purge step hides the steps after the checkpoint's,
        which the interrupted run may have written, as its CSVs are cut back to the checkpoint;
        TensorBoard then shows every step once."""
        if self._events is None:
            from torch.utils.tensorboard import SummaryWriter

            purge_step = self.resumed_at[-1] + 1 if self.resumed_at else None
            self._events = SummaryWriter(str(self.out), purge_step=purge_step)
        return self._events

    def _close_events(self, exit_code: int = 0) -> None:
        """Close the events file, and the Weights & Biases run if tracked (`exit_code` 1: it
        failed)."""
        if self._events is not None:
            self._events.close()
            self._events = None
        if self._tracked is not None:
            self._tracked.finish(exit_code=exit_code)
            self._tracked = None

    def log_eval(self, row: dict[str, Any]) -> None:
        """An evaluation's row into curve.csv and TensorBoard (eval/<column>); status.json's
        heartbeat with it; the listener of `reporting_evaluations`, if any, gets its numbers."""
        self.curve.append({**row, "wall_time_s": round(self.wall_time, 1)})
        write_text(self.out / "curve.csv", _csv(self.curve))
        if self.train:
            write_text(self.out / "train.csv", _csv(self.train))
        self._status("running")
        values = row_numbers(row)
        for key, value in values.items():
            self.events().add_scalar(f"eval/{key}", value, row["step"])
        self.events().flush()  # an evaluation is on disk for TensorBoard as it is for the CSV
        if self._tracked is not None:
            eval_values = {f"eval/{key}": value for key, value in values.items()}
            self._tracked.log(eval_values, step=row["step"])
        listener = _evaluation_listener.get()
        if listener is not None:
            listener({"step": row["step"], **values})

    def log_train(self, row: dict[str, Any]) -> None:
        """A train.csv row (written with the next evaluation) and its numbers into TensorBoard,
        tagged by their keys (`td3/critic_loss`)."""
        self.train.append(row)
        values = row_numbers(row)
        for key, value in values.items():
            self.events().add_scalar(key, value, row["step"])
        if self._tracked is not None:
            self._tracked.log(values, step=row["step"])

    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint keeps of the run: its curve and train rows, its wall time and the
        steps it resumed at before."""
        return {
            "curve": list(self.curve),
            "train": list(self.train),
            "wall_time": self.wall_time,
            "resumed_at": list(self.resumed_at),
        }

    def load_state_dict(self, state: dict[str, Any], step: int) -> None:
        """Go on from a checkpoint taken at `step`: its rows (the files rewritten to them), its
        wall time and its earlier resumes, this one added."""
        self.curve, self.train = list(state["curve"]), list(state["train"])
        self.start = time.time() - state["wall_time"]
        # checkpoints written before 2026-12-18 did not keep their resumes
        self.resumed_at = [*state.get("resumed_at", []), step]
        write_text(self.out / "curve.csv", _csv(self.curve))
        if self.train:
            write_text(self.out / "train.csv", _csv(self.train))
        else:
            (self.out / "train.csv").unlink(missing_ok=True)
        self._status("running")

    def finish(self, **summary: Any) -> None:
        """Mark the run complete, drop its checkpoint (unless kept), put a forced rerun in the
        old run's place, release the folder."""
        self._close_events()  # whole before status.json says complete
        if self.train:
            write_text(self.out / "train.csv", _csv(self.train))
        self._status("complete", **summary)
        if not self.keep_checkpoint:
            (self.out / CHECKPOINT).unlink(missing_ok=True)
        if self.staged:
            self._swap_in()
        self.release()

    def _swap_in(self) -> None:
        """Two renames put the complete staged run where the old one was; the old one goes
        last. A crash between them is completed by the next Run on the folder (`finish_swap`)."""
        old = beside(self.target, OLD)
        os.rename(self.target, old)
        os.rename(self.out, self.target)
        shutil.rmtree(old)
        self.out, self.staged = self.target, False

    def fail(self, reason: str) -> None:
        if not self.started:
            return
        if self.train:
            write_text(self.out / "train.csv", _csv(self.train))
        self._status("failed", reason=reason)
        self._close_events(exit_code=1)
        self.release()

    def release(self) -> None:
        """Close the events file and let other processes have the folder (also when the process
        ends)."""
        self._close_events()
        self.lock.release()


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

    def state_dict(self) -> dict[str, Any]:
        """The stats gathered since the last row (for checkpoints)."""
        means = {key: list(values) for key, values in self.means.items()}
        return {"means": means, "episode_returns": list(self.episode_returns)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.means = defaultdict(list, {k: list(v) for k, v in state["means"].items()})
        self.episode_returns = list(state["episode_returns"])

    def check(self, step: int) -> None:
        """Check the stats gathered since the last row now, before a row is due: a loop may see
        a diverged update sooner (its policy acts with NaN), and this names the loss."""
        check_finite({key: mean(values) for key, values in self.means.items()}, step, self.what)

    def step(self, step: int) -> None:
        """After env step `step`: write the row if one is due."""
        if step % self.every or not self.means:
            return
        row = {key: mean(values) for key, values in self.means.items()}
        check_finite(row, step, self.what)
        if self.episode_returns:
            row["train/episode_return"] = float(np.mean(self.episode_returns))
        self.run.log_train({"step": step, **row})
        self.means.clear()
        self.episode_returns.clear()
