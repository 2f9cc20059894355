"""The report's tables: ours beside the paper's, cell by cell, and the IQM aggregate per row.

A cell is one (row, column) of a suite at one scale: our final scores' mean, sample std
(ddof=1) and count over seeds, the paper's mean and std, and diff = ours - paper. The average
column is the mean of a row's task-column means, only when every task cell has a run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import trim_mean

from lwail.report.frame import NO_SUITE
from lwail.report.paper import AVERAGE, PaperTable

TASK_ORDER = ("hopper", "halfcheetah", "walker2d", "ant", "maze2d")
CELL_COLUMNS = ("row", "column", "n", "mean", "std", "paper_mean", "paper_std", "diff")
DASH = "—"
BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95


@dataclass(frozen=True)
class TableSpec:
    """What one report table shows: a suite's rows and task columns, and the paper's values."""

    suite: str
    title: str
    rows: tuple[str, ...]
    columns: tuple[str, ...]
    has_average: bool
    paper: pd.DataFrame | None
    """The paper's long-form values (row, column, paper_mean, paper_std), or None."""


@dataclass(frozen=True)
class Grid:
    """A table ready to render: a header and rows of cells, each cell a list of text lines."""

    header: list[str]
    rows: list[list[list[str]]]


def _ordered(values: Sequence[str], first: Sequence[str]) -> tuple[str, ...]:
    """`first` (those present or given), then the other `values` sorted."""
    return tuple(first) + tuple(sorted(set(values) - set(first)))


def table_specs(scores: pd.DataFrame, paper: dict[str, PaperTable]) -> list[TableSpec]:
    """One spec per suite: each paper table (shown even before any run), then every other suite
    the runs name, then the runs without a suite (rows = methods)."""
    others = sorted(set(scores["suite"].dropna()) - set(paper) - {NO_SUITE})
    suites = [*paper, *others, *([NO_SUITE] if (scores["suite"] == NO_SUITE).any() else [])]
    return [spec_for(suite, scores, paper.get(suite)) for suite in suites]


def spec_for(suite: str, scores: pd.DataFrame, table: PaperTable | None) -> TableSpec:
    """The paper's rows and columns first, then any the runs add (a label the paper lacks)."""
    runs = scores[scores["suite"] == suite]
    if table is not None:
        rows = _ordered(runs["row"], table.rows)
        columns = _ordered(runs["column"], table.columns)
        return TableSpec(suite, table.title, rows, columns, table.has_average, table.values)
    if suite == NO_SUITE:
        title = "Runs without a suite label (rows are methods)"
    else:
        title = f"{suite_title(suite)}: final scores (not a paper table)"
    return narrowed(TableSpec(suite, title, (), (), False, None), runs)


def suite_title(suite: str) -> str:
    """The caption of a suite file under suites/ (`make demo`'s), else "Suite NAME"."""
    from lwail.suites import load_suite, suite_names

    return load_suite(suite).title if suite in suite_names() else f"Suite {suite}"


def narrowed(spec: TableSpec, scores: pd.DataFrame) -> TableSpec:
    """A suite the paper lacks shows the rows and task columns its runs in `scores` fill (and
    no average); a paper table keeps all of its own."""
    if spec.paper is not None:
        return spec
    present = [c for c in TASK_ORDER if c in set(scores["column"])]
    rows, columns = _ordered(scores["row"], ()), _ordered(scores["column"], present)
    return TableSpec(spec.suite, spec.title, rows, columns, False, None)


def cells(scores: pd.DataFrame, spec: TableSpec) -> pd.DataFrame:
    """Every cell of `spec` from the final scores of one suite at one scale (CELL_COLUMNS)."""
    stats = scores.groupby(["row", "column"])["final"].agg(n="count", mean="mean", std="std")
    grid = pd.MultiIndex.from_product([spec.rows, spec.columns], names=["row", "column"])
    table = stats.reindex(grid).reset_index()
    table["n"] = table["n"].fillna(0).astype(int)
    if spec.has_average:
        table = pd.concat([table, averages(table)], ignore_index=True)
    paper = spec.paper if spec.paper is not None else pd.DataFrame(columns=list(CELL_COLUMNS[:2]))
    table = table.merge(paper, on=["row", "column"], how="left")
    table = table.reindex(columns=list(CELL_COLUMNS))
    table["diff"] = table["mean"] - table["paper_mean"]
    return table.astype({c: "float64" for c in CELL_COLUMNS[3:]})


def averages(table: pd.DataFrame) -> pd.DataFrame:
    """Per row: the mean over task columns of the cell means, NaN unless every cell has a run;
    n is the fewest seeds of any of its cells."""
    by_row = table.groupby("row", sort=False)
    fewest = by_row["n"].min()
    mean = by_row["mean"].mean().where(fewest > 0)
    return pd.DataFrame(
        {"row": mean.index, "column": AVERAGE, "n": fewest.to_numpy(), "mean": mean.to_numpy()}
    )


def _number(value: float, std: float = math.nan) -> str:
    if math.isnan(value):
        return DASH
    return f"{value:.2f}" if math.isnan(std) else f"{value:.2f} ± {std:.2f}"


def cell_lines(cell: dict[str, Any], scale: str | None, paper: bool = True) -> list[str]:
    """Ours (mean ± std), seeds and scale; with `paper`, the paper's value and the difference."""
    seeds = "" if cell["column"] == AVERAGE or not cell["n"] else f"n={cell['n']}, {scale}"
    lines = [_number(cell["mean"], cell["std"]), seeds]
    if paper:
        diff = DASH if math.isnan(cell["diff"]) else f"{cell['diff']:+.2f}"
        lines += [f"paper {_number(cell['paper_mean'], cell['paper_std'])}", f"Δ {diff}"]
    return lines


def cells_grid(table: pd.DataFrame, spec: TableSpec, scale: str | None) -> Grid:
    """The paper's layout: one line of cells per row, one column per task (and the average)."""
    columns = [*spec.columns, *([AVERAGE] if spec.has_average else [])]
    lookup = {(cell["row"], cell["column"]): cell for cell in table.to_dict("records")}
    paper = spec.paper is not None
    rows = [
        [[row], *(cell_lines(lookup[row, c], scale, paper) for c in columns)] for row in spec.rows
    ]
    return Grid(["row", *columns], rows)


def iqm_interval(
    groups: Sequence[np.ndarray], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """(IQM, low, high): the interquartile mean of all scores pooled and its CONFIDENCE
    percentile interval under rliable's stratified bootstrap (each task's runs resampled with
    replacement within the task). `groups` holds one array of run scores per task."""
    rng = np.random.default_rng(seed)
    point = float(trim_mean(np.concatenate(groups), 0.25))
    samples = np.concatenate([g[rng.integers(0, len(g), (reps, len(g)))] for g in groups], axis=1)
    boot = trim_mean(samples, 0.25, axis=1)
    tail = 50.0 * (1.0 - CONFIDENCE)
    low, high = np.percentile(boot, [tail, 100.0 - tail])
    return point, float(low), float(high)


def iqm_table(scores: pd.DataFrame) -> pd.DataFrame:
    """Per (suite, scale, row): tasks and runs covered, IQM and its interval."""
    rows = []
    for (suite, scale, row), runs in scores.groupby(["suite", "scale", "row"], sort=False):
        groups = [g.to_numpy(dtype=float) for _, g in runs.groupby("column")["final"]]
        iqm, low, high = iqm_interval(groups)
        rows.append((suite, scale, row, len(groups), len(runs), iqm, low, high))
    columns = ["suite", "scale", "row", "tasks", "runs", "iqm", "low", "high"]
    return pd.DataFrame(rows, columns=columns)


def iqm_grid(iqm: pd.DataFrame, rows: Sequence[str]) -> Grid:
    """One line per row of the table, in its order: IQM [low, high], tasks and runs."""
    indexed = iqm.set_index("row")
    lines = []
    for row in rows:
        if row not in indexed.index:
            lines.append([[row], [DASH], [DASH], [DASH]])
            continue
        r = indexed.loc[row]
        interval = f"{r['iqm']:.2f} [{r['low']:.2f}, {r['high']:.2f}]"
        lines.append([[row], [interval], [str(r["tasks"])], [str(r["runs"])]])
    return Grid(["row", f"IQM [{CONFIDENCE:.0%} CI]", "tasks", "runs"], lines)


def frame_grid(frame: pd.DataFrame) -> Grid:
    """Any frame as a grid of one-line cells (lists of runs)."""
    rows = [[[_plain(v)] for v in record] for record in frame.itertuples(index=False)]
    return Grid([str(c) for c in frame.columns], rows)


def _plain(value: object) -> str:
    if isinstance(value, float):
        return DASH if math.isnan(value) else f"{value:.2f}"
    return DASH if value is None or value is pd.NA else str(value)
