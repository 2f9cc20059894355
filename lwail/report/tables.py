"""The report's tables: ours beside the paper's, cell by cell, and the IQM over a row's tasks.

A table is shown once per budget its runs ran at (a scale and its env steps). A cell is one
(row, column) there: our runs' final scores (one per seed) and the paper's mean and std, both
labelled with their budget. The difference ours - paper is shown only where the budgets agree
(the paper's 1M env steps); elsewhere the caption says why it is left out. The small-sample
rules are `lwail.report.stats`'s: below MIN_SEEDS seeds a cell lists each seed's value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from lwail.report.paper import AVERAGE, PaperTable
from lwail.report.stats import CONFIDENCE, MIN_SEEDS, aggregate

TASK_ORDER = ("hopper", "halfcheetah", "walker2d", "ant", "maze2d")
SCALE_ORDER = ("paper", "quick", "demo", "smoke")
PAPER_STEPS = 1_000_000
"""The paper's budget: every value in its tables is after 1M env steps."""
DASH = "—"


@dataclass(frozen=True)
class Budget:
    """What a table's runs were given: a scale and its env steps (None if not recorded)."""

    scale: str
    steps: int | None

    @property
    def comparable(self) -> bool:
        """Whether our numbers may be set against the paper's as a difference."""
        return self.scale == "paper" and self.steps == PAPER_STEPS

    @property
    def short(self) -> str:
        return steps_text(self.steps)

    def __str__(self) -> str:
        return f"{self.scale} scale, {steps_text(self.steps)} env steps"


def steps_text(steps: int | None) -> str:
    """1000000 -> '1M', 200000 -> '200k', 1500 -> '1.5k'."""
    if steps is None:
        return "? steps"
    if steps >= 1_000_000:
        return f"{steps / 1_000_000:g}M"
    return f"{steps / 1000:g}k" if steps >= 1000 else str(steps)


def budgets(frame: pd.DataFrame) -> list[Budget]:
    """The budgets in `frame` (columns scale, budget), the paper's scale first, then smaller."""

    def order(budget: Budget) -> tuple[int, int]:
        rank = SCALE_ORDER.index(budget.scale) if budget.scale in SCALE_ORDER else len(SCALE_ORDER)
        return rank, -(budget.steps or 0)

    pairs = frame[["scale", "budget"]].drop_duplicates().itertuples(index=False)
    found = {Budget(s, None if pd.isna(b) else int(b)) for s, b in pairs}
    return sorted(found, key=order)


def at_budget(frame: pd.DataFrame, budget: Budget) -> pd.DataFrame:
    steps = frame["budget"].isna() if budget.steps is None else frame["budget"] == budget.steps
    return frame[(frame["scale"] == budget.scale) & steps]


@dataclass(frozen=True)
class TableSpec:
    """What one report table shows: rows, task columns and the paper's values (if a paper
    table)."""

    suite: str
    title: str
    rows: tuple[str, ...]
    columns: tuple[str, ...]
    has_average: bool
    paper: pd.DataFrame | None
    """The paper's long-form values (row, column, paper_mean, paper_std), or None."""
    quoted: tuple[str, ...] = ()
    """Rows whose numbers the paper quotes from another paper (its suite's `paper_only`: Table
    9's SMODICE, SAIL and ORIL), at a budget it does not state."""


def paper_spec(table: PaperTable) -> TableSpec:
    from lwail.report.cells import paper_grids  # cells reads the paper's tables too

    quoted = tuple(row.label for row in paper_grids()[table.name].rows if row.paper_only)
    return TableSpec(
        table.name, table.title, table.rows, table.columns, table.has_average, table.values, quoted
    )


def runs_spec(suite: str, title: str, runs: pd.DataFrame) -> TableSpec:
    """A grid that is not the paper's: the rows and task columns its runs fill, no average."""
    present = [c for c in TASK_ORDER if c in set(runs["column"])]
    columns = (*present, *sorted(set(runs["column"]) - set(present)))
    return TableSpec(suite, title, tuple(sorted(set(runs["row"]))), columns, False, None)


@dataclass(frozen=True)
class Grid:
    """A table ready to render: a header and rows of cells, each cell a list of text lines."""

    header: list[str]
    rows: list[list[list[str]]]


@dataclass(frozen=True)
class Cell:
    """One (row, column) at one budget: our runs' final scores by seed, the paper's value."""

    row: str
    column: str
    seeds: tuple[int, ...]
    values: tuple[float, ...]
    mean: float
    std: float
    """Sample std (ddof=1) over seeds; NaN below 2."""
    paper_mean: float = math.nan
    paper_std: float = math.nan
    fewest: int | None = None
    """The average column only: the fewest seeds of the row's task cells."""

    @property
    def n(self) -> int:
        return len(self.values) if self.fewest is None else self.fewest


def _paper(paper: pd.DataFrame | None, row: str, column: str) -> tuple[float, float]:
    if paper is None:
        return math.nan, math.nan
    match = paper[(paper["row"] == row) & (paper["column"] == column)]
    if match.empty:
        return math.nan, math.nan
    return float(match["paper_mean"].iloc[0]), float(match["paper_std"].iloc[0])


def table_cells(runs: pd.DataFrame, spec: TableSpec) -> list[Cell]:
    """Every cell of `spec` from the final scores of runs at one budget (columns row, column,
    seed, final), and the average column where the paper has one: the mean of the row's task
    means, only when every task cell has a run (the paper's Average)."""
    cells = []
    for row in spec.rows:
        task_cells = []
        for column in spec.columns:
            these = runs[(runs["row"] == row) & (runs["column"] == column)].sort_values("seed")
            values = tuple(float(v) for v in these["final"])
            mean = float(np.mean(values)) if values else math.nan
            std = float(np.std(values, ddof=1)) if len(values) > 1 else math.nan
            seeds = tuple(int(s) for s in these["seed"])
            paper = _paper(spec.paper, row, column)
            task_cells.append(Cell(row, column, seeds, values, mean, std, *paper))
        cells += task_cells
        if spec.has_average:
            fewest = min(c.n for c in task_cells)
            mean = float(np.mean([c.mean for c in task_cells])) if fewest else math.nan
            paper = _paper(spec.paper, row, AVERAGE)
            cells.append(Cell(row, AVERAGE, (), (), mean, math.nan, *paper, fewest=fewest))
    return cells


def _number(value: float, std: float = math.nan) -> str:
    if math.isnan(value):
        return DASH
    return f"{value:.2f}" if math.isnan(std) else f"{value:.2f} ± {std:.2f}"


def ours_lines(cell: Cell, budget: Budget) -> list[str]:
    """Our value: one seed's value, two seeds' mean and both values, or from MIN_SEEDS seeds
    mean ± std; with the budget."""
    if math.isnan(cell.mean):
        return [DASH]
    if cell.fewest is not None:
        return [f"{cell.mean:.2f}", f"over tasks · {budget.short}"]
    if cell.n == 1:
        return [f"{cell.mean:.2f}", f"seed {cell.seeds[0]} · {budget.short}"]
    if cell.n < MIN_SEEDS:
        each = ", ".join(f"s{s} {v:.2f}" for s, v in zip(cell.seeds, cell.values, strict=True))
        return [f"{cell.mean:.2f} (mean)", f"{each} · {budget.short}"]
    return [_number(cell.mean, cell.std), f"{cell.n} seeds · {budget.short}"]


def cell_lines(cell: Cell, budget: Budget, paper: bool, quoted: bool = False) -> list[str]:
    """Ours, then (with `paper`) the paper's value at its budget (a `quoted` one, from another
    paper, without one) and, only when the budgets agree, the difference."""
    lines = ours_lines(cell, budget)
    if not paper:
        return lines
    theirs = _number(cell.paper_mean, cell.paper_std)
    if quoted:
        lines.append(f"paper {theirs}, quoted from another paper")
        return lines
    lines.append(f"paper {theirs} · {steps_text(PAPER_STEPS)}")
    if budget.comparable and not math.isnan(cell.mean) and not math.isnan(cell.paper_mean):
        lines.append(f"Δ {cell.mean - cell.paper_mean:+.2f}")
    return lines


def cells_grid(cells: Sequence[Cell], spec: TableSpec, budget: Budget) -> Grid:
    """The paper's layout: one line of cells per row, one column per task (and the average)."""
    columns = [*spec.columns, *([AVERAGE] if spec.has_average else [])]
    lookup = {(c.row, c.column): c for c in cells}
    paper = spec.paper is not None
    rows = [
        [[row], *(cell_lines(lookup[row, c], budget, paper, row in spec.quoted) for c in columns)]
        for row in spec.rows
    ]
    return Grid(["row", *columns], rows)


def cells_frame(cells: Sequence[Cell], suite: str, budget: Budget) -> pd.DataFrame:
    """The cells as data (cells.csv): one line per cell with our mean, std, seeds and the
    paper's value."""
    return pd.DataFrame(
        [
            {
                "table": suite,
                "row": c.row,
                "column": c.column,
                "scale": budget.scale,
                "budget": budget.steps,
                "n": c.n,
                "mean": c.mean,
                "std": c.std,
                "seeds": " ".join(map(str, c.seeds)),
                "paper_mean": c.paper_mean,
                "paper_std": c.paper_std,
                "comparable": budget.comparable,
            }
            for c in cells
        ]
    )


def _task_groups(runs: pd.DataFrame, spec: TableSpec, row: str) -> list[np.ndarray]:
    """A row's final scores, one array per task of `spec` it has runs on, in seed order."""
    mine = runs[(runs["row"] == row) & runs["column"].isin(spec.columns)].sort_values("seed")
    return [g.to_numpy(dtype=float) for _, g in mine.groupby("column")["final"]]


def has_iqm(runs: pd.DataFrame, spec: TableSpec) -> bool:
    """Whether some row of `spec` has MIN_SEEDS seeds on every task it has runs on."""
    groups = [_task_groups(runs, spec, row) for row in spec.rows]
    return any(g and min(len(x) for x in g) >= MIN_SEEDS for g in groups)


def iqm_grid(runs: pd.DataFrame, spec: TableSpec) -> Grid:
    """Per row, its runs' final scores pooled over the table's tasks: the IQM (a mean when
    the trim removes nothing) and its interval, only for a row with MIN_SEEDS seeds on every
    task: an IQM of one or two runs a task keeps the middle tasks and drops the others, and
    would rank rows by which tasks those are."""
    lines = []
    for row in spec.rows:
        groups = _task_groups(runs, spec, row)
        if not groups:
            lines.append([[row], [DASH], [DASH], ["0"], ["0"]])
            continue
        fewest = min(len(g) for g in groups)
        if fewest < MIN_SEEDS:
            seeds = f"n/a: {fewest} seed{'s' if fewest > 1 else ''} a task"
            runs_in = str(sum(len(g) for g in groups))
            lines.append([[row], [seeds], ["n/a"], [str(len(groups))], [runs_in]])
            continue
        agg = aggregate(groups)
        value = f"{agg.value:.2f}" + (" (mean)" if agg.name == "mean" else "")
        interval = f"[{agg.low:.2f}, {agg.high:.2f}]" if agg.has_interval else "n/a"
        lines.append([[row], [value], [interval], [str(agg.tasks)], [str(agg.runs)]])
    header = ["row", "IQM over tasks", f"{CONFIDENCE:.0%} CI", "tasks", "runs"]
    return Grid(header, lines)


def frame_grid(frame: pd.DataFrame) -> Grid:
    """Any frame as a grid of one-line cells (lists of runs)."""
    rows = [[[_plain(v)] for v in record] for record in frame.itertuples(index=False)]
    return Grid([str(c) for c in frame.columns], rows)


def _plain(value: object) -> str:
    if isinstance(value, float):
        return DASH if math.isnan(value) else f"{value:.2f}"
    return DASH if value is None or value is pd.NA else str(value)


@dataclass(frozen=True)
class TableView:
    """One paper table at one budget: the runs filling its cells and the cells."""

    spec: TableSpec
    budget: Budget
    runs: pd.DataFrame
    cells: list[Cell]


def table_views(filled: pd.DataFrame, tables: list[PaperTable]) -> list[TableView]:
    views = []
    for table in tables:
        spec = paper_spec(table)
        mine = filled[filled["suite"] == table.name]
        for budget in budgets(mine):
            runs = at_budget(mine, budget)
            views.append(TableView(spec, budget, runs, table_cells(runs, spec)))
    return views
