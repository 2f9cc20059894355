"""Provenance and cost: where each run came from and what it took, and what differs from the
paper's setting. Everything per run is read from its folder (through the frame); the versions of
the machine that made the report are labelled as such, since older run folders record only
torch's.
"""

from __future__ import annotations

import json
import math
from importlib.metadata import PackageNotFoundError, version
from pathlib import PurePath

import pandas as pd

from lwail.report.tables import DASH, Grid, steps_text

REPORT_PACKAGES = (
    "torch",
    "gymnasium",
    "gymnasium-robotics",
    "mujoco",
    "minari",
    "stable-baselines3",
    "sb3-contrib",
    "imitation",
    "ray",
    "numpy",
    "pandas",
    "matplotlib",
    "typst",
)
PAPER_ENVS = {
    "hopper": ("Hopper-v2", 11),
    "halfcheetah": ("HalfCheetah-v2", 17),
    "walker2d": ("Walker2d-v2", 17),
    "ant": ("Ant-v2", 111),
    "ant-no-contacts": ("Ant-v2", 111),
    "halfcheetah-mismatch": ("HalfCheetah-v2, torso halved (SMODICE)", 17),
}
"""The paper's MuJoCo environments (gym with mujoco-py, D4RL's data) and their observation
sizes (D4RL's Ant-v2 had 111 dims, 84 of them contact forces that were all zeros; the suites'
Ant, `ant-no-contacts`, has the other 27). Its maze2d tasks are D4RL's of
the same name, 4 dims."""
MAZE_OBS = 4


def _text(value: object) -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return DASH
    return str(value)


def cells_text(suites: list[str]) -> str:
    """'T4 T5 F8': paper tables (T) and figures (F)."""
    marks = []
    for suite in suites:
        kind = suite.rstrip("0123456789")
        marks.append(kind[0].upper() + suite[len(kind) :])
    return " ".join(marks)


def runs_grid(scores: pd.DataFrame, matches: pd.DataFrame, filled: pd.DataFrame) -> Grid:
    """One line per counted run: its setting, task, seed, budget, evaluations, final score, the
    paper cells it fills and those it matches but another run of its seed fills."""
    header = ["run", "setting", "task", "seed", "scale", "evals", "final", "fills"]
    rows = []
    for run in scores.sort_values("run").itertuples():
        fills = set(filled[filled["run"] == run.run]["suite"])
        passed = set(matches[matches["run"] == run.run]["suite"]) - fills
        parts = [cells_text(sorted(fills, key=_table_order))] if fills else []
        if passed:
            parts.append(f"passed over: {cells_text(sorted(passed, key=_table_order))}")
        marks = "; ".join(parts) or DASH
        budget = f"{run.scale}, {steps_text(None if pd.isna(run.budget) else int(run.budget))}"
        line = [run.run, run.setting, run.task, _text(run.seed), budget]
        line += [str(run.evaluations), f"{run.final:.2f}", marks]
        rows.append([[x] for x in line])
    return Grid(header, rows)


def _table_order(suite: str) -> tuple[bool, int]:
    """Tables before figures, each by number."""
    kind = suite.rstrip("0123456789")
    return kind != "table", int(suite[len(kind) :])


def _commit(commit: object) -> tuple[str, str]:
    """(commit, tree): 'ab12cd3-dirty' -> ('ab12cd3', 'dirty')."""
    if not isinstance(commit, str) or commit in ("", "unknown"):
        return DASH, "not recorded"
    return commit.removesuffix("-dirty"), "dirty" if commit.endswith("-dirty") else "clean"


def machine_text(cpu: object, host: object) -> str:
    """A run's machine as its config.json records it: its CPU where recorded, else its host
    name (older runs record only that)."""
    if isinstance(cpu, str):
        return cpu
    return f"host {host}, CPU not recorded" if isinstance(host, str) else "not recorded"


def cost_grid(scores: pd.DataFrame) -> Grid:
    """Per run: the commit and whether its tree was clean, the machine, device, torch, python,
    threads and wall time."""
    header = ["run", "commit", "tree", "machine", "device", "torch", "python", "threads", "wall"]
    rows = []
    for run in scores.sort_values("run").itertuples():
        commit, tree = _commit(run.commit)
        device = _text(run.device) + (f" ({run.gpu})" if isinstance(run.gpu, str) else "")
        wall = DASH if pd.isna(run.wall_s) else f"{run.wall_s / 60:.1f} min"
        if isinstance(run.reused_from, str):
            wall = f"copy of {run.reused_from}"
        line = [run.run, commit, tree, machine_text(run.cpu, run.host), device, _text(run.torch)]
        rows.append([[x] for x in [*line, _text(run.python), _text(run.threads), wall]])
    return Grid(header, rows)


def total_cost(scores: pd.DataFrame) -> str:
    """The wall time of every run trained (a runner's copies cost nothing)."""
    trained = scores[scores["reused_from"].isna()]
    hours = trained["wall_s"].sum() / 3600
    unknown = int(trained["wall_s"].isna().sum())
    machines = trained.apply(lambda r: machine_text(r["cpu"], r["host"]), axis=1)
    on = ", ".join(f"{m} ({n} runs)" for m, n in sorted(machines.value_counts().items()))
    missing = f"; {unknown} runs do not record theirs" if unknown else ""
    return (
        f"Wall time in all: {hours:.2f} h over {len(trained)} trained runs (copies excluded"
        f"{missing}), on {on or 'machines not recorded'}. Runs shared their machine with "
        "others: not benchmarks."
    )


def expert_grid(scores: pd.DataFrame) -> Grid:
    """Per task: each expert dataset its runs imitate and its own normalized score (the
    runs' ceiling), or that older runs did not record it."""
    rows = []
    for (task, dataset), runs in scores.groupby(
        ["task", scores["expert_dataset_id"].fillna(DASH)], sort=True
    ):
        ceilings = sorted({round(float(s), 2) for s in runs["expert_score"].dropna()})
        ceiling = ", ".join(f"{c:.2f}" for c in ceilings) if ceilings else "not recorded"
        rows.append([[task], [str(dataset)], [ceiling], [str(len(runs))]])
    return Grid(["task", "expert dataset", "its normalized score (ceiling)", "runs"], rows)


def _short_path(path: object) -> str:
    """The file and its folder ('encoders/hopper-icvf.pt'), not a machine's local path."""
    if not isinstance(path, str):
        return "not recorded"
    parts = PurePath(path).parts
    return "/".join(parts[-2:])


def _steps(value: object) -> str:
    """ICVF steps as recorded (a float where pandas met a missing one): 20000.0 -> '20k'."""
    if isinstance(value, int | float) and not math.isnan(value):
        return steps_text(int(value))
    return DASH


def encoder_grid(scores: pd.DataFrame) -> Grid:
    """Per task and ICVF file: its training steps and data, as the run recorded them; for an
    older run, which records neither, the budget its config asked for (`icvf_steps`)."""
    icvf = scores[(scores["encoder"] == "auto") | scores["encoder_path"].notna()]
    rows = []
    keys = ["task", "encoder_path", "encoder_steps", "encoder_dataset"]
    for key, runs in icvf.groupby(keys, sort=True, dropna=False):
        task, path, steps, data = key
        if isinstance(path, str):
            made = [_short_path(path), _steps(steps), _text(data)]
        else:
            asked = {json.loads(c).get("icvf_steps") for c in runs["config"]}
            planned = ", ".join(_steps(a) for a in sorted(asked, key=str))
            made = ["not recorded", f"{planned} (config icvf_steps)", "not recorded"]
        rows.append([[str(task)], *([x] for x in made), [str(len(runs))]])
    return Grid(["task", "ICVF file", "steps", "trained on", "runs"], rows)


def input_form_grid(scores: pd.DataFrame) -> Grid:
    """Per setting with a Wasserstein critic: the form of the critic's input."""
    critics = scores[scores["input_form"].notna()]
    rows = [
        [[setting], [form], [str(len(runs))]]
        for (setting, form), runs in critics.groupby(["setting", "input_form"], sort=True)
    ]
    return Grid(["setting", "critic input", "runs"], rows)


def env_grid(tasks: list[str]) -> Grid:
    """Our environment of each task beside the paper's, and whether they differ."""
    from lwail.tasks import all_tasks

    rows = []
    for name in sorted(tasks):
        task = all_tasks().get(name)
        paper, paper_dim = PAPER_ENVS.get(name, ("not in the paper", None))
        if name.startswith("maze2d"):
            paper, paper_dim = f"{name} (D4RL)", MAZE_OBS
        ours = task.env_id if task else "unknown task"
        dim = task.obs_dim if task else None
        differs = "env version" + (
            f"; observation {dim} vs {paper_dim}" if dim != paper_dim else ""
        )
        line = [name, f"{ours} ({_text(dim)})", f"{paper} ({_text(paper_dim)})", differs]
        rows.append([[x] for x in line])
    return Grid(["task", "ours (obs. dim)", "the paper's (obs. dim)", "differs in"], rows)


def run_versions_grid(scores: pd.DataFrame) -> Grid:
    """What the run folders record of their software: torch, python and the libraries their
    numbers depend on (runs made before the libraries were recorded show a dash)."""
    keys = [scores[column].fillna(DASH) for column in ("torch", "python", "libraries")]
    rows = [
        [[_text(torch)], [_text(python)], [_text(libraries)], [str(len(runs))]]
        for (torch, python, libraries), runs in scores.groupby(keys, sort=True)
    ]
    return Grid(["torch", "python", "libraries", "runs"], rows)


def report_versions_grid() -> Grid:
    """The machine that made the report: its versions, which need not be the runs'."""
    rows = []
    for name in REPORT_PACKAGES:
        try:
            found = version(name)
        except PackageNotFoundError:
            found = "not installed"
        rows.append([[name], [found]])
    return Grid(["package", "version on the machine that made this report"], rows)
