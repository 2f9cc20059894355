"""Run folders -> one tidy frame: the single entry point every table and figure reads.

`load_results(root)` walks `root` for folders holding a `config.json` or a `status.json`
(whatever the path layout) and returns one row per (run, evaluation step):

  run                 the folder, relative to `root`
  suite, row          config.json's labels (the suite and row that made it); a run made by
                      `lwail train` has no labels: suite NO_SUITE, row = its method. Labels only
                      name the run's own grid: which paper cells it fills is decided from its
                      config (`lwail.report.cells`)
  method, task        config.json's method and config.task
  column              the table column the task fills (TASK_COLUMN: maze2d-* -> maze2d, ...)
  seed, scale         config.seed, config.scale (else labels.scale, else UNKNOWN_SCALE)
  budget              config.total_steps: the env steps its scale gives (BC's own budget is in
                      batches: `short_of_budget`)
  encoder, num_trajectories, subsample, expert_dataset
                      config fields (None where a method has none)
  status              status.json's status; "interrupted" for one that says running while no
                      process holds its folder (`lwail.lock`); "missing" / "unreadable" when it
                      cannot be read
  reason              why the run is not counted; None for a counted run
  commit, host, cpu, platform, device, gpu, torch, python, threads
                      provenance: config.json's commit (with "-dirty" when tracked files had
                      changed), its machine record, config.device
  wall_s, reused_from status.json's wall time; the folder a runner copied the run from (a copy
                      cost nothing)
  expert_dataset_id, expert_score, encoder_path, encoder_steps, encoder_dataset, input_form
                      what newer config.json record of the expert data (its own normalized
                      score is the run's ceiling), the ICVF file and the critic's input form;
                      None for older runs
  config              the recorded config as JSON text (the cell matching reads it)
  step, METRICS...    curve.csv's columns (NaN where a curve lacks one, or for a run whose
                      curve cannot be read, which keeps one row with step NaN)

Only complete runs with a readable config and curve are counted (`reason` is None); the others
stay in the frame with their reason, so that the report can list them. BC's `step` is a gradient
batch, not an env step (it trains the batches of imitation's benchmark).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lwail.errors import UserError
from lwail.lock import holder

METRICS = (
    "return",
    "return_std",
    "normalized_score",
    "normalized_score_std",
    "episode_length",
    "true_reward_per_step",
    "action_square_per_step",
    "pseudo_reward",
    "pseudo_reward_raw",
    "wall_time_s",
)
RUN_COLUMNS = (
    "run",
    "suite",
    "row",
    "method",
    "task",
    "column",
    "seed",
    "scale",
    "budget",
    "encoder",
    "num_trajectories",
    "subsample",
    "expert_dataset",
    "status",
    "reason",
    "commit",
    "host",
    "cpu",
    "platform",
    "device",
    "gpu",
    "torch",
    "python",
    "libraries",
    "threads",
    "wall_s",
    "reused_from",
    "expert_dataset_id",
    "expert_score",
    "encoder_path",
    "encoder_steps",
    "encoder_dataset",
    "input_form",
    "config",
)
COLUMNS = (*RUN_COLUMNS, "step", *METRICS)
REQUIRED_CURVE = ("step", "normalized_score")
NO_SUITE = "(no suite)"
UNKNOWN_SCALE = "unknown"
TASK_COLUMN = {"halfcheetah-mismatch": "halfcheetah", "ant-no-contacts": "ant"}
"""Tasks filling another task's column: Table 9's learner acts in HalfCheetah."""

FINAL_EVALS = 3
"""How many of a run's last evaluations its final score averages: the mean of the last 3, the
one definition the report and the tables of `lwail report --fill` share (a single evaluation
swings by tens of points at one seed)."""
CORRELATED = ("pseudo_reward", "pseudo_reward_raw")
"""Curve columns whose Pearson r and Spearman rho with the true reward per step, over a run's
evaluations after its first critic update, `final_scores` gives as `r_<column>` and
`rho_<column>` (Figures 8 and 9)."""


class Unreadable(Exception):
    """A run file that is missing or cannot be parsed; the message is the skip reason."""


def task_column(task: str | None) -> str | None:
    """The paper's table column for `task`: maze2d-umaze/medium/large all fill 'maze2d'."""
    if task is None:
        return None
    return "maze2d" if task.startswith("maze2d") else TASK_COLUMN.get(task, task)


def load_results(root: Path) -> pd.DataFrame:
    """Every run under `root` as one tidy frame (columns COLUMNS, described above)."""
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"results folder {root} does not exist")
    frames = [read_run(folder, root) for folder in run_folders(root)]
    if not frames:
        return pd.DataFrame(columns=list(COLUMNS))
    frame = pd.concat(frames, ignore_index=True)[list(COLUMNS)]
    for column in ("seed", "budget"):
        frame[column] = pd.to_numeric(frame[column], errors="coerce").astype("Int64")
    return frame


def run_folders(root: Path) -> list[Path]:
    """Folders under `root` holding a config.json or a status.json, sorted."""
    found = {path.parent for name in ("config.json", "status.json") for path in root.rglob(name)}
    return sorted(found)


def read_run(folder: Path, root: Path) -> pd.DataFrame:
    """One run's rows; a problem with any of its files becomes its `reason`, never an error."""
    info: dict[str, Any] = dict.fromkeys(RUN_COLUMNS)
    info["run"] = folder.relative_to(root).as_posix()
    reasons: list[str] = []
    try:
        info.update(describe(folder))
    except Unreadable as exc:
        reasons.append(str(exc))
    info["status"], why = read_status(folder)
    if why:
        reasons.append(why)
    try:
        curve = read_curve(folder)
    except Unreadable as exc:
        reasons.append(str(exc))
        curve = pd.DataFrame({name: [np.nan] for name in ("step", *METRICS)})
    short = None if reasons else short_of_budget(folder, curve)
    if short:
        reasons.append(short)
    info["reason"] = "; ".join(reasons) or None
    return curve.assign(**info)


BATCH_STEPS = ("bc",)
"""Methods whose curve counts gradient batches: their budget (the batches of imitation's
benchmark, or epochs over the expert pairs) is what status.json's `steps` records, not
total_steps."""


def short_of_budget(folder: Path, curve: pd.DataFrame) -> str | None:
    """Why a complete run's curve does not count: it stops before its budget, config.total_steps
    (or, for BATCH_STEPS methods, status.json's steps). A PPO learner trains whole rollouts, so
    its last evaluation may fall up to one rollout short (GAIL trains floor(total_steps /
    rollout_steps) rounds). None when it reaches it, or when the files give no budget."""
    record = _read_json(folder / "config.json")
    config = record["config"]
    if record["method"] in BATCH_STEPS:
        budget = _read_json(folder / "status.json").get("steps")
    else:
        budget = config.get("total_steps")
    if not isinstance(budget, int):
        return None
    ppo = config.get("ppo") if isinstance(config.get("ppo"), dict) else {}
    slack = max(int(ppo.get("rollout_steps") or 1) - 1, 0)
    last = curve["step"].max()
    if last >= budget - slack:
        return None
    return f"curve.csv stops at step {last:g} of its budget {budget}"


def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise Unreadable(f"no {path.name}")
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise Unreadable(f"{path.name} unreadable: {type(exc).__name__}") from None


def describe(folder: Path) -> dict[str, Any]:
    """The run's identity and provenance from its config.json and status.json (labels, method,
    task, seed, scale, budget, machine, commit, expert data, encoder, wall time)."""
    record = _read_json(folder / "config.json")
    config = record.get("config") if isinstance(record, dict) else None
    if not isinstance(config, dict) or not record.get("method") or not config.get("task"):
        raise Unreadable("config.json lacks its method, config or config.task")
    labels = record.get("labels") or {}
    machine = record.get("machine") or {}
    critic = config.get("critic") if isinstance(config.get("critic"), dict) else {}
    return {
        "suite": labels.get("suite") or NO_SUITE,
        "row": labels.get("row") or record["method"],
        "method": record["method"],
        "task": config["task"],
        "column": task_column(config["task"]),
        "seed": config.get("seed"),
        "scale": config.get("scale") or labels.get("scale") or UNKNOWN_SCALE,
        "budget": config.get("total_steps"),
        "encoder": config.get("encoder"),
        "num_trajectories": config.get("num_trajectories"),
        "subsample": config.get("subsample"),
        "expert_dataset": config.get("expert_dataset"),
        "commit": record.get("commit"),
        "host": machine.get("host"),
        "cpu": machine.get("cpu"),
        "platform": machine.get("platform"),
        "device": config.get("device"),
        "gpu": machine.get("cuda"),
        "torch": machine.get("torch"),
        "python": machine.get("python"),
        "libraries": ", ".join(
            f"{name} {v}" for name, v in sorted((machine.get("libraries") or {}).items()) if v
        )
        or None,
        "threads": machine.get("threads"),
        "wall_s": _wall_time(folder),
        "reused_from": record.get("reused_from"),
        **{key: config.get(key) for key in PROVENANCE},
        "input_form": critic.get("input_form"),
        "config": json.dumps(config, sort_keys=True),
    }


PROVENANCE = (
    "expert_dataset_id",
    "expert_score",
    "encoder_path",
    "encoder_steps",
    "encoder_dataset",
)
"""config.json fields that newer runs record (`lwail.methods.recorded_config`)."""


def _wall_time(folder: Path) -> float | None:
    try:
        status = _read_json(folder / "status.json")
    except Unreadable:
        return None
    wall = status.get("wall_time_s") if isinstance(status, dict) else None
    return float(wall) if isinstance(wall, int | float) else None


def read_status(folder: Path) -> tuple[str, str | None]:
    """(status, why the run is not counted, None if it is complete)."""
    try:
        status = _read_json(folder / "status.json")
    except Unreadable as exc:
        missing = not (folder / "status.json").is_file()
        return ("missing" if missing else "unreadable"), f"{exc} (half-written)"
    state = status.get("status") if isinstance(status, dict) else None
    if state == "complete":
        return state, None
    if state == "failed":
        reason = str(status.get("reason") or "no reason given").strip().splitlines()
        return state, f"failed: {reason[0] if reason else 'no reason given'}"
    if state == "running" and holder(folder) is None:
        return "interrupted", "interrupted (no process holds it; the same command resumes it)"
    return str(state), f"status {state}"


def read_curve(folder: Path) -> pd.DataFrame:
    """curve.csv as numbers, sorted by step, with every METRICS column (NaN where absent)."""
    path = folder / "curve.csv"
    if not path.is_file():
        raise Unreadable("no curve.csv")
    try:
        curve = pd.read_csv(path)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise Unreadable(f"curve.csv unreadable: {type(exc).__name__}") from None
    missing = [name for name in REQUIRED_CURVE if name not in curve.columns]
    if missing or curve.empty:
        raise Unreadable(f"curve.csv has no evaluations with {', '.join(REQUIRED_CURVE)}")
    curve = curve.reindex(columns=["step", *METRICS])
    try:
        curve = curve.apply(pd.to_numeric).astype("float64")
    except (ValueError, TypeError):
        raise Unreadable("curve.csv holds values that are not numbers") from None
    if not np.isfinite(curve[list(REQUIRED_CURVE)].to_numpy()).all():
        raise Unreadable("curve.csv has a missing or non-finite step or normalized_score")
    return curve.sort_values("step", ignore_index=True)


def counted(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows of runs that count: complete, with a readable config and curve."""
    return frame[frame["reason"].isna()]


def skipped(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per run that does not count: run, status, reason."""
    rows = frame[frame["reason"].notna()].drop_duplicates("run")
    return rows[["run", "status", "reason"]].reset_index(drop=True)


def final_scores(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per counted run: its RUN_COLUMNS, `evaluations`, `final_step`, `final` (the mean
    normalized score of its last FINAL_EVALS evaluations: the one definition of a run's final
    score) and `r_<column>` for each CORRELATED column (NaN below 3 evaluations that log it)."""
    runs = counted(frame).sort_values(["run", "step"])
    by_run = runs.groupby("run", sort=True)
    last = by_run.tail(FINAL_EVALS).groupby("run", sort=True)
    scores = pd.DataFrame(
        {
            "evaluations": by_run["step"].count(),
            "final_step": last["step"].max(),
            "final": last["normalized_score"].mean(),
        }
    )
    for column in CORRELATED:
        for kind, prefix in (("pearson", "r"), ("spearman", "rho")):
            values = {run: correlation(curve, column, kind) for run, curve in by_run}
            scores[f"{prefix}_{column}"] = pd.Series(values, dtype="float64")
    info = runs.drop_duplicates("run").set_index("run")[list(RUN_COLUMNS[1:])]
    return info.join(scores).reset_index()


def after_first_update(curve: pd.DataFrame) -> pd.DataFrame:
    """A run's evaluations after its critic's first update: the step-0 evaluation (and any
    before config.learning_starts) scores an untrained critic, whose pseudo-reward sits near
    sigmoid(0) = 0.5 whatever the agent does, and alone can make or break a correlation."""
    first = 0
    if "config" in curve.columns and len(curve):
        starts = json.loads(curve["config"].iloc[0]).get("learning_starts")
        first = starts if isinstance(starts, int | float) else 0
    return curve[curve["step"] > first]


def correlation(curve: pd.DataFrame, column: str, kind: str = "pearson") -> float:
    """Pearson r (or Spearman rho, `kind`) of `column` with the true reward per step over one
    run's evaluations after its first critic update (`after_first_update`); NaN below 3
    evaluations that log both, or when either is constant."""
    from scipy.stats import pearsonr, spearmanr

    both = after_first_update(curve)[[column, "true_reward_per_step"]].dropna()
    if len(both) < 3 or (both.std() == 0).any():
        return float("nan")
    test = pearsonr if kind == "pearson" else spearmanr
    return float(test(both[column], both["true_reward_per_step"]).statistic)
