"""Run a suite's trials: each a Ray Tune trial (`ray`), or one after another in this process
(`serial`, for debugging). Both executors call `execute_trial`, which trains one run into its
folder with `run_method`; the runner decides nothing about the grid (`lwail.experiments.suites`
does).

Resuming is by the run folders, not by Tune's experiment state, so it works the same for both
executors and across crashes: a trial whose status.json says `complete` is not run again
(checked before scheduling and again when the trial starts); any other trial (`running` when the
runner was killed, `failed`, no folder) runs again in its folder: the off-policy methods and
IQ-Learn resume from the checkpoint of their last evaluation (`lwail.checkpoint`), so
does a trial Ray retries after a crash; the PPO-based methods resume from their last evaluation too,
their envs starting new episodes; BC starts over from step 0.

Reuse: a trial whose exact run (same method, same resolved config, hence the same seed) is
complete in another suite's folder under the same storage gets a copy of it instead of a
rerun: the paper's Tables 4-8 share their LWAIL row. The copy's config.json and status.json say
`reused_from`. `reuse=False` (`--no-reuse`) trains every trial itself.

A trial that raises is retried up to `max_failures` times; bad input (a UserError, e.g. a
missing dataset) is reported at once, since a retry cannot fix it. Failures never stop the
grid. At the end `<storage>/<suite>/<scale>/summary.json` lists every trial's state.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import secrets
import shutil
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from lwail.errors import UserError
from lwail.experiments.suites import Trial, suite_root
from lwail.io import write_json
from lwail.runs import read_status, reporting_evaluations

EXECUTORS = ("ray", "serial")
RAY_TEMP_DIR = Path(os.environ.get("LWAIL_RAY_TMP") or f"/tmp/lwail-ray-{os.getuid()}")
"""Where a local Ray instance keeps its session files (RAY_TMPDIR); short, since Ray's socket
paths must fit 107 bytes."""
OBJECT_STORE_BYTES = 200 * 1024**2
"""Trials pass only small dicts through Ray; the default store would reserve 30% of memory."""
RAYLET_WAIT_S = 120
"""How long Ray's processes wait on the raylet (Ray's default, 30 s, was too short on a loaded
2-core machine)."""
WORKER_NICENESS = 0
"""Ray starts its workers at niceness 15, where any other busy process (a training in another
shell) starves a trial to a few percent of a core: trials are the work, so they run at 0."""
AUTH_ENV = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")
DATA_ENV = ("MINARI_DATASETS_PATH", "LWAIL_CACHE")
"""Where data and encoders live, passed to every trial as the driver sees them."""


@dataclass(frozen=True)
class Resources:
    """What one trial holds; fractional GPUs let several trials share one."""

    cpus: float = 1.0
    gpus: float = 0.0

    @property
    def device(self) -> str:
        return "cuda" if self.gpus > 0 else "cpu"

    @property
    def threads(self) -> int:
        """torch CPU threads per trial: one per whole CPU held, at least one."""
        return max(1, int(self.cpus))


def trial_spec(trial: Trial, resources: Resources) -> dict[str, Any]:
    """A trial as the plain dict an executor hands to `execute_trial` (Ray pickles it)."""
    return {
        "id": trial.id,
        "method": trial.method,
        "task": trial.task,
        "seed": trial.seed,
        "scale": trial.scale,
        "overrides": dict(trial.overrides),
        "out": str(trial.out.resolve()),
        "labels": trial.labels,
        "device": resources.device,
        "threads": resources.threads,
        "env": {k: os.environ[k] for k in DATA_ENV if os.environ.get(k)},
    }


def _complete(out: Path) -> bool:
    status = read_status(out)
    return bool(status) and status.get("status") == "complete"


def _outcome(out: Path) -> dict[str, Any]:
    """The last evaluation of a complete run and its wall time."""
    result: dict[str, Any] = {"status": "complete"}
    try:
        with open(out / "curve.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        result["step"] = int(float(rows[-1]["step"]))
        result["normalized_score"] = float(rows[-1]["normalized_score"])
    except (OSError, IndexError, KeyError, ValueError):
        pass
    result["wall_time_s"] = (read_status(out) or {}).get("wall_time_s")
    return result


def execute_trial(spec: dict[str, Any]) -> dict[str, Any]:
    """Train one trial into its folder and return its outcome ({"status": "complete" | "failed",
    "normalized_score" or "reason", ...}). A complete folder is left alone. Bad input comes
    back as a failure; anything else raises, for the executor to retry."""
    out = Path(spec["out"])
    if _complete(out):
        return {**_outcome(out), "already": True}
    os.environ.update(spec["env"])
    import torch

    from lwail.experiments.registry import get_method
    from lwail.methods import run_method

    threads = torch.get_num_threads()
    torch.set_num_threads(spec["threads"])
    try:
        method = get_method(spec["method"])
        config = method.config(
            spec["scale"],
            **spec["overrides"],
            task=spec["task"],
            seed=spec["seed"],
            device=spec["device"],
        )
        run_method(method, config, out, progress=False, labels=spec["labels"])
    except UserError as exc:
        return {"status": "failed", "reason": str(exc)}
    finally:
        torch.set_num_threads(threads)
    return _outcome(out)


def ray_trainable(config: dict[str, Any]) -> None:
    """The Tune function trainable: one trial, on the CPUs and GPUs Tune gave it (its torch
    threads and device from them). Each evaluation is reported to Tune as the run logs it
    (`"status": "running"` and the curve's numbers: step, return, normalized_score, ...), then
    the trial's outcome, its last result."""
    from ray import tune

    granted = tune.get_context().get_trial_resources().required_resources
    resources = Resources(cpus=granted.get("CPU", 1.0), gpus=granted.get("GPU", 0.0))
    spec = {**config["trial"], "device": resources.device, "threads": resources.threads}
    with reporting_evaluations(lambda values: tune.report({"status": "running", **values})):
        outcome = execute_trial(spec)
    tune.report(outcome)


def _reason(exc: BaseException) -> str:
    """One line for an exception; a Ray task error is unwrapped to the trial's own."""
    cause = getattr(exc, "cause", None) or exc
    text = str(cause).strip().splitlines()
    return f"{type(cause).__name__}: {text[0]}" if text else type(cause).__name__


def _hms(seconds: float) -> str:
    seconds = int(seconds)
    return f"{seconds // 3600}h{seconds // 60 % 60:02d}m{seconds % 60:02d}s"


class GridProgress:
    """A line per finished trial, with the count so far, the failures and an ETA from the
    throughput since the start."""

    def __init__(self, total: int, stream: TextIO | None = None) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.finished_ids: set[str] = set()
        self.start = time.time()
        # None: sys.stdout as it is when a line is written. Tune pickles the callback that
        # holds this object, and a captured stdout (pytest's, say) does not pickle.
        self.stream = stream

    def say(self, text: str) -> None:
        print(text, file=self.stream or sys.stdout, flush=True)

    def finished(self, trial_id: str, result: dict[str, Any]) -> None:
        self.done += 1
        self.finished_ids.add(trial_id)
        ok = result.get("status") == "complete"
        self.failed += not ok
        if ok:
            score = result.get("normalized_score")
            detail = "score " + (f"{score:.1f}" if score is not None else "?")
            if result.get("wall_time_s") is not None:
                detail += f" in {_hms(result['wall_time_s'])}"
        else:
            detail = str(result.get("reason", "failed")).splitlines()[0]
        elapsed = time.time() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        self.say(
            f"[{self.done}/{self.total}] {'done' if ok else 'FAILED'} {trial_id}: {detail} "
            f"| {self.failed} failed | elapsed {_hms(elapsed)} | ETA {_hms(eta)}"
        )

    def retrying(self, trial_id: str, reason: str) -> None:
        self.say(f"retrying {trial_id} after: {reason}")


@contextmanager
def _locked(root: Path) -> Iterator[None]:
    """One runner per suite folder at a time (an flock, released when the process dies)."""
    import fcntl

    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise UserError(f"another lwail suite run is using {root} (it holds .lock)") from None
        yield


def _config_json(trial: Trial, device: str) -> Any:
    """The config a trial's run would record, as config.json holds it."""
    from lwail.config import to_dict
    from lwail.experiments.registry import get_method

    method = get_method(trial.method)
    config = method.config(
        trial.scale, **trial.overrides, task=trial.task, seed=trial.seed, device=device
    )
    return json.loads(json.dumps(to_dict(config), sort_keys=True, default=str))


def find_reusable(trial: Trial, storage: Path, device: str) -> Path | None:
    """A complete run of another suite under `storage` with the trial's method and config."""
    wanted: Any = None
    pattern = f"*/{trial.scale}/*/{trial.task}/seed{trial.seed}/status.json"
    for status_file in sorted(Path(storage).glob(pattern)):
        folder = status_file.parent
        if folder.resolve() == trial.out.resolve() or not _complete(folder):
            continue
        try:
            recorded = json.loads((folder / "config.json").read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if recorded.get("method") != trial.method:
            continue
        wanted = wanted if wanted is not None else _config_json(trial, device)
        config = recorded.get("config") or {}
        # A run may record more than its config (LWAIL adds the encoder file it resolved).
        if all(config.get(key) == value for key, value in wanted.items()):
            return folder
    return None


def copy_run(source: Path, trial: Trial, storage: Path) -> None:
    """Copy a complete run's files into the trial's folder under its own labels; status.json
    last, so that the copy counts only once it is whole."""
    origin = str(source.relative_to(storage)) if source.is_relative_to(storage) else str(source)
    trial.out.mkdir(parents=True, exist_ok=True)
    (trial.out / "status.json").unlink(missing_ok=True)
    files = {p.name for p in source.iterdir() if p.is_file() and not p.name.startswith(".")}
    for stale in trial.out.iterdir():
        if stale.is_file() and not stale.name.startswith(".") and stale.name not in files:
            stale.unlink()
    for name in sorted(files - {"config.json", "status.json"}):
        shutil.copyfile(source / name, trial.out / f".{name}.copy")
        os.replace(trial.out / f".{name}.copy", trial.out / name)
    recorded = json.loads((source / "config.json").read_text())
    write_json(
        trial.out / "config.json", {**recorded, "labels": trial.labels, "reused_from": origin}
    )
    write_json(trial.out / "status.json", {**(read_status(source) or {}), "reused_from": origin})


def start_ray(
    address: str | None = None, num_cpus: int | None = None, num_gpus: int | None = None
) -> bool:
    """Join the cluster at `address` (else at RAY_ADDRESS, as `ray.init` and Ray's CLI read
    it), or start a local Ray instance set up for this machine; True if this call connected
    (the caller shuts Ray down). An instance this process already runs (a test's) is used as it
    is. `num_cpus` and `num_gpus` size a local instance; a cluster has its own.

    Local instance: no dashboard, no usage stats, a 200 MB object store, session files under
    RAY_TEMP_DIR, a longer raylet wait, workers at normal priority (the last three through the
    environment variables Ray's processes read: RAY_TMPDIR and Ray's own settings as
    RAY_<name>), and token authentication with a token made for this process and its children,
    so that Ray does not write ~/.ray/auth_token. A user's own RAY_AUTH_* settings are left
    alone; joining a cluster with RAY_AUTH_TOKEN (or _PATH) set turns token mode on, without
    which Ray would not send it. Ray reads RAY_AUTH_MODE when it is first imported: token mode
    is its default (Ray 2.61), so only the token matters to a process that imported it
    before."""
    address = address or os.environ.get("RAY_ADDRESS")
    if address and (num_cpus is not None or num_gpus is not None):
        raise UserError(
            f"--num-cpus sizes a local Ray instance; the cluster at {address!r} "
            "(--address or RAY_ADDRESS) has its own"
        )
    imported = sys.modules.get("ray")
    if imported is not None and imported.is_initialized():
        return False
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # Tune's legacy reporter: verbose=0 is quiet
    quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address:
        # A token given by environment (the cluster's) is sent only in token mode.
        if not os.environ.get("RAY_AUTH_MODE") and any(os.environ.get(k) for k in AUTH_ENV):
            os.environ["RAY_AUTH_MODE"] = "token"
        import ray

        try:
            ray.init(address=address, **quiet)
        except Exception as exc:
            raise UserError(f"cannot join the Ray cluster at {address!r}: {_reason(exc)}") from None
        return True
    if not any(os.environ.get(k) for k in AUTH_ENV):
        os.environ["RAY_AUTH_MODE"] = "token"
        os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    os.environ["RAY_TMPDIR"] = str(RAY_TEMP_DIR)
    os.environ.setdefault("RAY_raylet_start_wait_time_s", str(RAYLET_WAIT_S))
    os.environ["RAY_worker_niceness"] = str(WORKER_NICENESS)  # noqa: SIM112 - Ray's own name
    import ray

    try:
        ray.init(
            num_cpus=num_cpus,
            num_gpus=num_gpus,
            include_dashboard=False,
            object_store_memory=OBJECT_STORE_BYTES,
            **quiet,
        )
    except Exception as exc:
        ray.shutdown()
        raise UserError(
            f"cannot start a local Ray instance: {_reason(exc)} (logs under {RAY_TEMP_DIR}; "
            "or run with --executor serial)"
        ) from None
    return True


def _tune_dirname(trial: Any) -> str:
    return trial.config["trial"]["id"].replace("/", "_")


def _tune_callback(progress: GridProgress) -> Any:
    from ray import tune

    def trial_id(trial: Any) -> str:
        return trial.config["trial"]["id"]

    def error(trial: Any) -> str:
        try:
            exc = trial.get_pickled_error()
        except Exception:  # not written yet, or unreadable: the run's own reason will do
            exc = None
        if exc is not None:
            return _reason(exc)
        status = read_status(Path(trial.config["trial"]["out"])) or {}
        reason = status.get("reason") if status.get("status") == "failed" else None
        return str(reason).splitlines()[0] if reason else "the trial raised"

    class Progress(tune.Callback):
        def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            progress.finished(trial_id(trial), trial.last_result or {})

        def on_trial_recover(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            progress.retrying(trial_id(trial), error(trial))

        def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            progress.finished(trial_id(trial), {"status": "failed", "reason": error(trial)})

    return Progress()


def _run_ray(
    specs: list[dict[str, Any]],
    progress: GridProgress,
    root: Path,
    resources: Resources,
    max_failures: int,
    max_concurrent: int | None,
    shutdown: bool,
) -> dict[str, str]:
    """Every spec as a Tune trial on the Ray instance `start_ray` connected to; returns
    {trial id: reason} of those that failed. `shutdown`: disconnect at the end."""
    import ray

    # Tune logs each trial error with its traceback; the progress line and status.json say it.
    logging.getLogger("ray.tune.execution.tune_controller").setLevel(logging.CRITICAL)
    logging.getLogger("ray.tune.tune").setLevel(logging.CRITICAL)
    # A trial that fails before its first evaluation has no metrics for Tune to fetch.
    logging.getLogger("ray.tune.analysis.experiment_analysis").setLevel(logging.ERROR)
    try:
        from ray import tune

        tuner = tune.Tuner(
            tune.with_resources(ray_trainable, {"cpu": resources.cpus, "gpu": resources.gpus}),
            param_space={"trial": tune.grid_search(specs)},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=max_concurrent,
                reuse_actors=False,
                trial_dirname_creator=_tune_dirname,
            ),
            run_config=tune.RunConfig(
                storage_path=str((root / "_tune").resolve()),
                name=f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}",
                failure_config=tune.FailureConfig(max_failures=max_failures),
                verbose=0,
                callbacks=[_tune_callback(progress)],
            ),
        )
        errors: dict[str, str] = {}
        for result in tuner.fit():
            spec = (result.config or {}).get("trial")
            if spec is None:
                continue
            if result.error is not None:
                errors[spec["id"]] = _reason(result.error)
            elif (result.metrics or {}).get("status") == "failed":
                errors[spec["id"]] = str(result.metrics.get("reason"))
        return errors
    finally:
        if shutdown:
            ray.shutdown()


def _check_fits(resources: Resources, connected: bool) -> None:
    """Refuse a trial larger than the whole Ray cluster (Tune would wait for it forever)."""
    import ray

    total = ray.cluster_resources()
    for key, need in (("CPU", resources.cpus), ("GPU", resources.gpus)):
        if need > total.get(key, 0):
            if connected:
                ray.shutdown()
            raise UserError(
                f"a trial asks for {need:g} {key}, the Ray cluster has {total.get(key, 0):g}"
            )


def _run_serial(
    specs: list[dict[str, Any]], progress: GridProgress, max_failures: int
) -> dict[str, str]:
    """Every spec in this process, in order, with the same retries as Tune's."""
    errors: dict[str, str] = {}
    for spec in specs:
        for attempt in range(max_failures + 1):
            try:
                result = execute_trial(spec)
            except Exception as exc:
                result = {"status": "failed", "reason": _reason(exc)}
                if attempt < max_failures:
                    progress.retrying(spec["id"], result["reason"])
                    continue
            break
        if result["status"] != "complete":
            errors[spec["id"]] = str(result["reason"])
        progress.finished(spec["id"], result)
    return errors


def run_trials(
    trials: Sequence[Trial],
    *,
    storage: Path,
    executor: str = "ray",
    resources: Resources | None = None,
    max_failures: int = 2,
    max_concurrent: int | None = None,
    address: str | None = None,
    num_cpus: int | None = None,
    reuse: bool = True,
    stream: TextIO | None = None,
) -> dict[str, Any]:
    """Run the trials (one suite at one scale) that are not complete yet; write and return the
    summary. Ctrl-C stops the grid; the summary is still written, then KeyboardInterrupt
    goes on up."""
    if executor not in EXECUTORS:
        raise UserError(f"unknown executor {executor!r}; valid: {', '.join(EXECUTORS)}")
    if not trials:
        raise UserError("no trials to run")
    if len({(t.suite, t.scale) for t in trials}) != 1:
        raise ValueError("run_trials takes the trials of one suite at one scale")
    resources = resources or Resources()
    storage = Path(storage)
    root = suite_root(storage, trials[0].suite, trials[0].scale)
    out = stream or sys.stdout
    started = time.time()
    with _locked(root):
        how: dict[str, str] = {}
        for trial in trials:
            if _complete(trial.out):
                how[trial.id] = "already"
            elif reuse and (source := find_reusable(trial, storage, resources.device)):
                copy_run(source, trial, storage)
                how[trial.id] = "reused"
                print(f"reused {trial.id} <- {source}", file=out, flush=True)
        pending = [trial_spec(t, resources) for t in trials if t.id not in how]
        print(
            f"{trials[0].suite} at {trials[0].scale}: {len(trials)} trials, "
            f"{len(how)} complete already, {len(pending)} to run ({executor})",
            file=out,
            flush=True,
        )
        progress = GridProgress(len(pending), stream)
        errors: dict[str, str] = {}
        connected = executor == "ray" and bool(pending) and start_ray(address, num_cpus)
        if executor == "ray" and pending:
            _check_fits(resources, connected)
        try:
            if pending and executor == "ray":
                errors = _run_ray(
                    pending, progress, root, resources, max_failures, max_concurrent, connected
                )
            elif pending:
                errors = _run_serial(pending, progress, max_failures)
        finally:
            for trial_id in progress.finished_ids:
                how.setdefault(trial_id, "ran")
            summary = summarize(trials, how, errors, executor, started)
            write_json(root / "summary.json", summary)
            print_summary(summary, root / "summary.json", out)
    return summary


def summarize(
    trials: Sequence[Trial],
    how: dict[str, str],
    errors: dict[str, str],
    executor: str,
    started: float,
) -> dict[str, Any]:
    """Every trial's state as its folder says it (`complete`, `failed` with the reason, or
    `unfinished`), and how this invocation got it there (`already` complete, `reused`, `ran`,
    or `not run`)."""
    entries: dict[str, dict[str, Any]] = {}
    for trial in trials:
        status = read_status(trial.out) or {}
        entry: dict[str, Any] = {"row": trial.row, "how": how.get(trial.id, "not run")}
        if status.get("status") == "complete":
            entry.update(_outcome(trial.out))
        elif status.get("status") == "failed" or trial.id in errors:
            reason = status.get("reason") or errors.get(trial.id) or "failed"
            entry.update(status="failed", reason=str(reason).splitlines()[0])
        else:
            entry.update(status="unfinished")
        entries[trial.id] = entry
    states = [e["status"] for e in entries.values()]
    ways = [e["how"] for e in entries.values()]
    return {
        "suite": trials[0].suite,
        "scale": trials[0].scale,
        "executor": executor,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started)),
        "wall_time_s": round(time.time() - started, 1),
        "counts": {
            "trials": len(trials),
            **{state: states.count(state) for state in ("complete", "failed", "unfinished")},
            **{way.replace(" ", "_"): ways.count(way) for way in ("already", "reused", "ran")},
        },
        "failed": [
            {"trial": trial_id, "reason": e["reason"]}
            for trial_id, e in entries.items()
            if e["status"] == "failed"
        ],
        "trials": entries,
    }


def print_summary(summary: dict[str, Any], path: Path, stream: TextIO) -> None:
    c = summary["counts"]
    new = c["complete"] - c["already"] - c["reused"]
    print(
        f"{summary['suite']} at {summary['scale']}: {c['trials']} trials: {c['complete']} complete "
        f"({c['already']} already, {c['reused']} reused, {new} new), "
        f"{c['failed']} failed, {c['unfinished']} unfinished",
        file=stream,
    )
    for failure in summary["failed"]:
        print(f"  FAILED {failure['trial']}: {failure['reason']}", file=stream)
    if c["failed"] or c["unfinished"]:
        print("the same command again resumes: complete runs are kept, the rest run", file=stream)
    print(f"summary: {path}", file=stream, flush=True)
