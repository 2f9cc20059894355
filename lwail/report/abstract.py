"""Page 1: the report as an abstract. What was run (scale, seeds, encoders, experts, tasks), the
headline numbers beside the paper's with n, what each claim's test found, how these runs depart
from the paper, and the report's own commit, date and machine.

The departures are read from the runs' recorded configs (budgets, ICVF steps, expert data,
tasks), so that the list stays true as runs change; only what a config cannot say (which policy
recorded the expert data) is a sentence of its own, named as such.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from lwail.paths import relative_to_cwd
from lwail.report.appendix import hyperparameter_departures
from lwail.report.cells import EMBEDDINGS
from lwail.report.document import Block, Plot, Table, Text
from lwail.report.frame import FINAL_EVALS
from lwail.report.provenance import machine_text
from lwail.report.stats import MARGIN, MIN_SEEDS
from lwail.report.tables import DASH, PAPER_STEPS, TASK_ORDER, Grid, TableView, steps_text
from lwail.report.verdicts import FEW, VERDICTS, Outcome, Verdict, budget_text
from lwail.runs import source_git

HEADLINE = (("table5", "LWAIL", "LWAIL (ICVF)"), ("table10", "TD3", "TD3 on the true reward"))
"""The headline rows: (paper table, its row, how page 1 names it)."""
RELEASE_ICVF = "300k-600k"
"""The ICVF steps of the authors' released encoders (docs/algorithm.md, "ICVF budget")."""
OWN_EXPERTS = "lwail/"
"""Expert dataset ids this project recorded (`lwail data expert`); Minari's are `mujoco/...`."""


def report_stamp() -> str:
    """'commit e9fecfc (tracked files changed since), of 2026-12-23, on an AMD EPYC (x86_64)':
    the code that made the report, its commit's date (not today's, so that a rerun of the same
    commit gives the same report) and the machine's CPU."""
    import platform

    commit = source_git("rev-parse", "--short", "HEAD") or "unknown"
    dirty = " (tracked files changed since)" if source_git("status", "--porcelain", "-uno") else ""
    date = source_git("log", "-1", "--format=%cs", "HEAD") or "an unknown date"
    cpu = _cpu() or platform.processor() or "an unrecorded CPU"
    return f"commit {commit}{dirty}, of {date}, on {cpu} ({platform.machine()})"


def _cpu() -> str:
    cpuinfo = Path("/proc/cpuinfo")
    if not cpuinfo.is_file():
        return ""
    for line in cpuinfo.read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return ""


def _counts(values: pd.Series, unit: str = "run") -> str:
    """'20k (52 runs), 40k (1 run)'."""
    counts = Counter(values)
    return ", ".join(f"{v} ({n} {unit}{'s' if n > 1 else ''})" for v, n in sorted(counts.items()))


def icvf_steps(scores: pd.DataFrame) -> pd.Series:
    """Per ICVF-based run, the steps its encoder trained: `encoder_steps` as recorded, else the
    `icvf_steps` its config asked for."""
    icvf = scores[~scores["encoder"].isin(EMBEDDINGS) & scores["encoder"].notna()]
    asked = icvf["config"].map(_asked)
    steps = icvf["encoder_steps"].where(icvf["encoder_steps"].notna(), asked)
    return steps.map(lambda s: steps_text(int(s)) if pd.notna(s) else "not recorded")


def _asked(config: str) -> float:
    value = json.loads(config).get("icvf_steps")
    return float(value) if isinstance(value, int | float) else math.nan


def departures(scores: pd.DataFrame, filled: pd.DataFrame) -> list[str]:
    """How these runs depart from the paper's, one line each, from what their configs record."""
    from lwail.tasks import all_tasks

    lines = []
    budgets = scores.apply(lambda r: f"{r.scale} scale, {steps_text(r.budget)}", axis=1)
    short = scores["budget"].fillna(0) < PAPER_STEPS
    if short.any():
        lines.append(
            f"Env steps: {_counts(budgets)}, not the paper's {steps_text(PAPER_STEPS)}: no "
            "cell below it is set against the paper's as a difference."
        )
    per_cell = filled.groupby(["suite", "row", "column", "budget"])["seed"].nunique()
    lines.append(
        f"Seeds: {_counts(per_cell.map(lambda n: f'{n} a cell'), 'cell')} of the paper's cells "
        f"that hold runs (the paper: 5 a cell). A comparison needs {MIN_SEEDS} seeds a task on "
        "both sides."
    )
    steps = icvf_steps(scores)
    if len(steps):
        checks = scores.loc[steps.index, "config"].map(encoder_check)
        line = (
            f"ICVF encoders' training steps: {_counts(steps)}, not the release's "
            f"{RELEASE_ICVF}. The encoder check (`lwail icvf check`), as runs record it: "
            f"{_counts(checks)}."
        )
        if (checks != PASSES).any():
            line += (
                " Every cell resting on an encoder that does not pass it (LWAIL and the +ICVF "
                "rows) is provisional"
            )
            if ((steps == steps_text(UNTRAINED_STEPS)) & (checks == NOT_CHECKED)).any():
                line += (
                    f"; the project's {steps_text(UNTRAINED_STEPS)}-step encoders fail it "
                    "(lwail/bundled/encoders/README.md)"
                )
            line += "."
        lines.append(line)
    ids = scores["expert_dataset_id"].fillna("not recorded")
    own = ids.str.startswith(OWN_EXPERTS)
    expert = f"Expert data: {int(own.sum())} runs imitate this project's own recordings"
    lines.append(
        f"{expert} (`lwail data expert`, ids `{OWN_EXPERTS}<task>/expert-v0`) of RL Zoo TQC "
        "policies (TRPO for Ant; docs/algorithm.md), not D4RL's expert-v2"
        + (f"; other runs: {_counts(ids[~own])}." if (~own).any() else ".")
    )
    tasks = all_tasks()
    ants = sorted(t for t in set(scores["task"]) if t.startswith("ant"))
    if ants:
        runs = Counter(scores["task"])
        dims = ", ".join(
            f"`{t}` {tasks[t].obs_dim} dims ({runs[t]} run{'s' if runs[t] > 1 else ''})"
            for t in sorted(ants, key=lambda t: -runs[t])
            if t in tasks
        )
        labelled = " A run on the 105-dim `ant` is labelled with its task." if "ant" in ants else ""
        lines.append(
            f"Ant: {dims}, not D4RL's "
            "111 (84 of them contact forces, all zero under MuJoCo 2). The paper's Ant column "
            f"holds `ant-no-contacts`.{labelled}"
        )
    envs = sorted({tasks[t].env_id for t in set(scores["task"]) if t in tasks})
    lines.append(
        f"Environments: gymnasium 1.x with MuJoCo ({', '.join(envs)}), not gym's -v2 tasks "
        "with mujoco-py."
    )
    mazes = sorted(t for t in set(scores["task"]) if t.startswith("maze2d"))
    if mazes:
        lines.append(
            f"Maze2d: {', '.join(f'`{m}`' for m in mazes)} is our choice for Table 10's Maze2D "
            "column and the heat map; the paper does not name its maze."
        )
    hyperparameters = hyperparameter_departures(scores)
    if hyperparameters:
        lines.append(hyperparameters)
    lines.append(
        "Table 9's SMODICE, SAIL and ORIL are not run here: their numbers are quoted from the "
        "SMODICE paper, as the paper quotes them."
    )
    return lines


PASSES, FAILS, NOT_CHECKED = "passes", "fails", "not recorded"
UNTRAINED_STEPS = 20_000
"""The ICVF steps of the project's first encoders, which fail the encoder check."""


def encoder_check(config: str) -> str:
    """A run's encoder check as its config.json records it (`lwail.training.encoders`): PASSES,
    FAILS, or NOT_CHECKED (older runs, and encoders never checked)."""
    check = json.loads(config).get("encoder_check")
    if not isinstance(check, dict):
        return NOT_CHECKED
    return PASSES if check.get("passes") else FAILS


def _headline_cells(views: list[TableView]) -> list[tuple[str, str, dict[str, object]]]:
    """(row name, its budget, {task column: its Cell}) of each HEADLINE row, at the first
    budget its table ran at."""
    found = []
    for suite, row, name in HEADLINE:
        view = next((v for v in views if v.spec.suite == suite), None)
        if view is None:
            continue
        cells = {c.column: c for c in view.cells if c.row == row and c.column in TASK_ORDER}
        found.append((name, view.budget.short, cells))
    return found


def _ours(cell: object) -> str:
    mean, std, n = cell.mean, cell.std, cell.n  # type: ignore[attr-defined]
    if math.isnan(mean):
        return DASH
    spread = f" ± {std:.1f}" if n >= MIN_SEEDS else ""
    return f"{mean:.1f}{spread} (n = {n})"


def _paper(cell: object) -> str:
    mean, std = cell.paper_mean, cell.paper_std  # type: ignore[attr-defined]
    if math.isnan(mean):
        return DASH
    return f"{mean:.1f}" + (f" ± {std:.1f}" if not math.isnan(std) else "") + " (n = 5)"


def headline_grid(views: list[TableView]) -> Grid:
    """Ours beside the paper's, per task, for the headline rows."""
    rows = []
    headline = _headline_cells(views)
    columns = [c for c in TASK_ORDER if any(c in cells for _, _, cells in headline)]
    for name, budget, cells in headline:
        values = [[_ours(cells[c]), _paper(cells[c])] if c in cells else [DASH] for c in columns]
        rows.append([[name], [f"ours, {budget}", "paper, 1M"], *values])
    return Grid(["row", "", *columns], rows)


def headline_figure(views: list[TableView]) -> Figure | None:
    """LWAIL's final score per task, each seed a dot, beside the paper's mean ± std."""
    found = {name: (budget, cells) for name, budget, cells in _headline_cells(views)}
    if HEADLINE[0][2] not in found:
        return None
    budget, cells = found[HEADLINE[0][2]]
    columns = [c for c in TASK_ORDER if c in cells]
    figure = Figure(figsize=(5.2, 1.4), layout="constrained")
    ax = figure.subplots()
    for i, column in enumerate(columns):
        cell = cells[column]
        ours = np.asarray(cell.values, dtype=float)  # type: ignore[attr-defined]
        label = f"ours, each seed ({budget} steps)" if i == 0 else None
        ax.plot(np.full(len(ours), i - 0.12), ours, "o", color="tab:blue", ms=4, label=label)
        paper = (cell.paper_mean, cell.paper_std)  # type: ignore[attr-defined]
        if not math.isnan(paper[0]):
            label = "paper, mean ± std (1M steps, 5 seeds)" if i == 0 else None
            ax.errorbar(i + 0.12, *paper, fmt="D", color="black", ms=4, label=label)
    ax.axhline(0, color="gray", lw=0.6)
    ticks = [f"{c}\n(n = {cells[c].n})" for c in columns]  # type: ignore[attr-defined]
    ax.set_xticks(range(len(columns)), ticks)
    ax.set_ylabel("D4RL-normalized score\n(0 random, 100 expert)")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=6)
    ax.set_title("LWAIL (ICVF): final score per task", fontsize=8)
    return figure


def claims_grid(found: list[Verdict]) -> Grid:
    """One line per claim: its verdict and the comparisons' in brief."""
    rows = [
        [
            [f"{v.claim.title}: {v.claim.text}"],
            [f"**{v.verdict}**", budget_text(v.budget)],
            [f"{o.comparison}: {_brief(o)}" for o in v.outcomes] or ["no run fills its cells"],
        ]
        for v in found
    ]
    return Grid(["the paper's claim", "ours", "its comparisons"], rows)


def _brief(outcome: Outcome) -> str:
    """A comparison's verdict in a few words: below MIN_SEEDS, how many tasks' signs favour A
    (each sign is in section 1); else the verdict."""
    if outcome.verdict != FEW or outcome.seeds is None:
        return outcome.verdict
    signs = outcome.signs.split(", ")
    ahead = sum(" +" in sign for sign in signs)
    return f"n = {min(outcome.seeds)}: A ahead on {ahead} of {len(signs)} tasks"


def front_page(
    frame: pd.DataFrame,
    scores: pd.DataFrame,
    filled: pd.DataFrame,
    views: list[TableView],
    found: list[Verdict],
    results: Path,
) -> list[Block]:
    """Page 1: what was run and by what, the headline numbers, the claims' verdicts, the
    departures from the paper."""
    folders = frame["run"].nunique()
    results = relative_to_cwd(results)
    tally = Counter(v.verdict for v in found)
    verdicts = ", ".join(f"{tally[v]} {v}" for v in VERDICTS if tally[v])
    machines = scores.apply(lambda r: machine_text(r["cpu"], r["host"]), axis=1)
    hosts = _counts(machines) if len(scores) else "none"
    summary = (
        f"This report sets our runs of *Latent Wasserstein Adversarial Imitation Learning* "
        f"(LWAIL) and its baselines beside the paper's Tables 4-10 and Figures 8-9. It was made "
        f"by `lwail report --results {results}` at {report_stamp()}, from {folders} run "
        f"folders ({len(scores)} counted; machines: {hosts}). A run's score is D4RL-normalized "
        f"(0 random, 100 expert), the mean of its last {FINAL_EVALS} evaluations. Of the "
        f"paper's {len(found)} claims: {verdicts or 'none tested'}. The verdicts rest on the "
        f"interval of the difference between two rows (section 1), with an equivalence margin "
        f"of {MARGIN:g} normalized points for a \u201cdoes not beat\u201d claim, and need "
        f"{MIN_SEEDS} seeds a task on both sides."
    )
    blocks: list[Block] = [Text(summary)]
    if views:
        blocks.append(Table("Headline: ours beside the paper's, per task", headline_grid(views)))
    figure = headline_figure(views)
    if figure is not None:
        caption = (
            "LWAIL's final score on each task: our seeds (dots) beside the paper's mean ± std "
            "(diamonds). n: our seeds."
        )
        blocks.append(Plot("headline", caption, figure))
    blocks.append(Table("The paper's claims, and what our runs say", claims_grid(found)))
    lines = "\n".join(f"- {line}" for line in departures(scores, filled))
    blocks.append(Text(f"**How these runs depart from the paper's**\n{lines}"))
    return blocks
