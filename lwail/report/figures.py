"""The report's figures, as matplotlib `Figure`s (no pyplot, no display, no LaTeX).

Learning curves (normalized score against env step, one panel per task, one line per row;
BC, whose step is a gradient batch, on panels of its own), Figures 8 and 9 (pseudo-reward and
true reward per step over training) and the maze2d reward heat map (section 4.1). Seeds are
drawn one by one below MIN_SEEDS, as a mean and a ± std band from there on. Titles are short:
what a figure shows in full is its caption in the document.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.ticker import FuncFormatter

from lwail.report.frame import BATCH_STEPS, correlation
from lwail.report.stats import MIN_SEEDS
from lwail.report.tables import budgets

if TYPE_CHECKING:
    from lwail.envs.maze2d import Layout

WIDTH = 7.0
"""Inches: the PDF's text width."""
PANEL_HEIGHT = 2.1
PER_ROW = 3
"""Panels per row of a learning-curve figure (a pseudo-reward figure has one task a row)."""
TRUE_COLOR = "tab:gray"


def band(runs: pd.DataFrame, value: str) -> pd.DataFrame:
    """Per step over the runs: mean and sample std (0 where one run) of `value`."""
    stats = runs.dropna(subset=[value]).groupby("step")[value].agg(["mean", "std"])
    return stats.fillna({"std": 0.0}).reset_index()


def _panels(count: int, per_row: int, extra_height: float = 0.4) -> tuple[Figure, list[Axes]]:
    rows, columns = math.ceil(count / per_row), min(count, per_row)
    width = WIDTH * max(columns, 2) / max(per_row, 2)  # panels keep their width; 2 at least
    figure = Figure(figsize=(width, PANEL_HEIGHT * rows + extra_height), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[count:]:
        ax.set_visible(False)
    for ax in axes[:count]:
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: steps_label(x)))
    return figure, list(axes[:count])


def steps_label(x: float) -> str:
    """Tick labels: 0, 500, 200k, 1M."""
    if abs(x) >= 1_000_000:
        return f"{x / 1_000_000:g}M"
    return f"{x / 1000:g}k" if abs(x) >= 1000 else f"{x:g}"


def draw_seeds(
    ax: Axes,
    runs: pd.DataFrame,
    value: str,
    color: str | None = None,
    style: str = "-",
    alpha: float = 0.9,
    marker: str | None = None,
) -> str:
    """`value` against step: each seed (run) on its own below MIN_SEEDS, else the mean and a
    ± std band; `marker` on every fourth evaluation. Returns the colour used."""
    marks = {"marker": marker, "markevery": 4, "ms": 3} if marker else {}
    if runs["run"].nunique() >= MIN_SEEDS:
        stats = band(runs, value)
        (line,) = ax.plot(
            stats["step"], stats["mean"], style, color=color, lw=1.2, alpha=alpha, **marks
        )
        low, high = stats["mean"] - stats["std"], stats["mean"] + stats["std"]
        ax.fill_between(stats["step"], low, high, color=line.get_color(), alpha=alpha / 4, lw=0)
        return line.get_color()
    for _, run in runs.dropna(subset=[value]).groupby("run"):
        (line,) = ax.plot(run["step"], run[value], style, color=color, lw=1.0, alpha=alpha, **marks)
        color = line.get_color()
    return color or "black"


MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*", "<", ">")
TRUE_REWARD = ("td3", "td3-sigmoid")
"""Methods that learn from the task's true reward: they imitate no expert, so their panels
draw no expert ceiling."""
SCORE_LABEL = "D4RL-normalized score\n(0 random, 100 expert)"


def row_style(index: int) -> dict[str, str]:
    """A row's colour, line style and marker: the ten tab10 colours, solid, then dashed, then
    dotted, each with its own marker, so that 30 rows stay apart (in grey print too)."""
    return {
        "color": f"C{index % 10}",
        "style": ("-", "--", ":")[(index // 10) % 3],
        "marker": MARKERS[(index + 3 * (index // 10)) % len(MARKERS)],
    }


def _paper_axis(ax: Axes, budget: float) -> float:
    """The x axis from 0 to the runs' budget, with a labelled place beside it for the paper's
    value at its 1M steps; returns that place."""
    place = budget * 1.25  # far enough from the budget's tick that their labels stay apart
    ticks = [t for t in np.linspace(0, budget, 5)]
    ax.set_xlim(-0.02 * budget, budget * 1.36)
    ax.axvline(budget * 1.1, color="lightgray", lw=0.6)
    ax.set_xticks([*ticks, place], [*(steps_label(t) for t in ticks), "paper\n1M"])
    return place


def seeds_text(runs: pd.DataFrame) -> str:
    """The seeds of a row's runs, over all its tasks: 'seed 0', 'seeds 0, 1, 2'."""
    seeds = sorted({int(s) for s in runs["seed"].dropna()})
    return f"seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))}"


def learning_curves(
    runs: pd.DataFrame,
    rows: Sequence[str],
    columns: Sequence[str],
    title: str,
    paper: pd.DataFrame | None = None,
    experts: dict[str, float] | None = None,
    behind: pd.DataFrame | None = None,
) -> Figure:
    """Normalized score against step per task column that has runs, each row its own colour,
    line style and marker (`row_style`). BC's rows get panels of their own, their x axis
    gradient batches. The x axis runs to the runs' budget; the paper's final value, where
    given, is a diamond in the row's colour at a place beside it labelled "paper 1M". The
    expert data's own score (the ceiling) is a black dotted line, on panels where a row
    imitates. `behind`: longer runs of the same rows (`lwail.report.context`), dashed and faint
    in the row's colour, with a grey line at the env-step budget of `runs` (the x axis then runs
    to theirs)."""
    batch = runs["row"].isin(set(runs[runs["method"].isin(BATCH_STEPS)]["row"]))
    panels = [
        (column, batches)
        for batches in (False, True)
        for column in columns
        if not runs[(runs["column"] == column) & (batch == batches)].empty
    ]
    legend_rows = math.ceil((len(rows) + 2) / 3)
    figure, axes = _panels(max(len(panels), 1), PER_ROW, 0.3 + 0.15 * legend_rows)
    if not panels:
        axes[0].text(0.5, 0.5, "no complete runs", ha="center", transform=axes[0].transAxes)
    styles = {row: row_style(i) for i, row in enumerate(rows)}
    drawn: dict[str, str] = {}
    ceiling = marked = longer = False
    for ax, (column, batches) in zip(axes, panels, strict=False):
        here = runs[(runs["column"] == column) & (batch == batches)]
        behind_here = False
        on_paper: list[tuple[str, tuple[float, float]]] = []
        for row in rows:
            these = here[here["row"] == row]
            if these.empty:
                continue
            style = styles[row]
            if behind is not None:
                past = behind[(behind["column"] == column) & (behind["row"] == row)]
                if not past.empty:
                    draw_seeds(ax, past, "normalized_score", style["color"], "--", alpha=0.45)
                    behind_here = longer = True
            draw_seeds(
                ax, these, "normalized_score", style["color"], style["style"], 0.9, style["marker"]
            )
            drawn[row] = f"{row} ({seeds_text(runs[runs['row'] == row])})"
            value = _paper_value(paper, row, column)
            if value is not None and not batches:
                on_paper.append((row, value))
        end = float(here["step"].max())
        if behind_here and not batches:
            ax.axvline(here["budget"].max(), color=TRUE_COLOR, lw=0.8)
            end = float(behind[behind["column"] == column]["step"].max())
        if on_paper:
            place = _paper_axis(ax, end)
            for row, (mean, std) in on_paper:
                ax.errorbar(place, mean, yerr=std, fmt="D", color=styles[row]["color"], ms=4)
            marked = True
        else:
            ax.set_xlim(0, end)
        imitates = not set(here["method"]) <= set(TRUE_REWARD)
        if experts and column in experts and imitates:
            ax.axhline(experts[column], color="black", ls=":", lw=1)
            ceiling = True
        ax.set_title(column + (" (BC: batches)" if batches else ""))
        ax.set(xlabel="gradient batch" if batches else "env step", ylabel=SCORE_LABEL)
    handles = [
        Line2D(
            [],
            [],
            color=styles[r]["color"],
            ls=styles[r]["style"],
            marker=styles[r]["marker"],
            ms=3,
            label=drawn[r],
        )
        for r in rows
        if r in drawn
    ]
    if ceiling:
        handles.append(Line2D([], [], color="black", ls=":", label="expert data (ceiling)"))
    if marked:
        label = "paper, mean ± std at 1M steps"
        handles.append(Line2D([], [], color="gray", marker="D", ls="", label=label))
    if longer and behind is not None:
        scales = ", ".join(sorted({b.scale for b in budgets(behind)}))
        label = f"dashed: {scales} scale ({seeds_text(behind)})"
        handles.append(Line2D([], [], color="gray", ls="--", alpha=0.45, label=label))
    if handles:
        figure.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3))
    figure.suptitle(title, fontsize=9)
    return figure


def _paper_value(paper: pd.DataFrame | None, row: str, column: str) -> tuple[float, float] | None:
    """The paper's (mean, std; 0 if not given) of a cell, or None."""
    if paper is None:
        return None
    match = paper[(paper["row"] == row) & (paper["column"] == column)]
    if match.empty or not np.isfinite(match["paper_mean"].iloc[0]):
        return None
    std = match["paper_std"].iloc[0]
    return float(match["paper_mean"].iloc[0]), float(std) if np.isfinite(std) else 0.0


PSEUDO_LABELS = {"pseudo_reward": "sigmoid(-f)", "pseudo_reward_raw": "-f"}
"""How a figure names a pseudo-reward column: the critic's f, through the sigmoid or not."""


def per_seed_r(runs: pd.DataFrame, value: str) -> str:
    """'s0: r 0.93, rho 0.88': each run's Pearson r and Spearman rho of `value` with the true
    reward per step, over its evaluations after the first critic update."""
    parts = []
    for seed, run in runs.groupby("seed"):
        r, rho = (correlation(run, value, kind) for kind in ("pearson", "spearman"))
        shown = ["n/a" if math.isnan(x) else f"{x:.2f}" for x in (r, rho)]
        parts.append(f"s{seed}: r {shown[0]}, \u03c1 {shown[1]}")
    return "; ".join(parts)


def pseudo_reward_figure(
    variants: Sequence[tuple[str, pd.DataFrame, str]], columns: Sequence[str], title: str
) -> Figure:
    """One panel per (variant, task): a variant is (label, its runs, the pseudo-reward
    column). The pseudo-reward (left axis, blue) and the true reward per step (right axis, gray,
    dashed) over training, with each seed's r and rho (after the first critic update) in the
    panel. A task's panels share their axes where they plot the same quantity."""
    panels = [(v, c) for c in columns for v in variants]
    figure, axes = _panels(len(panels), len(variants), extra_height=0.55)
    same = len({value for _, _, value in variants}) == 1
    twins: dict[str, Axes] = {}
    for i, (ax, ((label, runs, value), column)) in enumerate(zip(axes, panels, strict=True)):
        first = axes[i - i % len(variants)]
        if same and ax is not first:
            ax.sharey(first)
        these = runs[runs["column"] == column]
        ax.set_title(f"{column}: {label}")
        if these.empty:
            ax.text(0.5, 0.5, "no complete runs", ha="center", va="center", transform=ax.transAxes)
            continue
        draw_seeds(ax, these, value, "tab:blue")
        twin = ax.twinx()
        if column in twins:
            twin.sharey(twins[column])
        twins.setdefault(column, twin)
        draw_seeds(twin, these, "true_reward_per_step", TRUE_COLOR, "--")
        twin.set_ylabel("true reward / step", color=TRUE_COLOR)
        ax.set_xlim(0, float(these["step"].max()))
        ax.set(xlabel="env step", ylabel=f"pseudo-reward {PSEUDO_LABELS.get(value, value)}")
        ax.text(0.02, 0.04, per_seed_r(these, value), transform=ax.transAxes, fontsize=6)
    handles = [
        Line2D([], [], color="tab:blue", label="pseudo-reward (left axis)"),
        Line2D([], [], color=TRUE_COLOR, ls="--", label="true reward per step (right axis)"),
    ]
    figure.legend(handles=handles, loc="outside lower center", ncols=2)
    figure.suptitle(title, fontsize=9)
    return figure


def reward_heatmap(
    values: np.ndarray,
    maze: Layout,
    per_cell: int,
    title: str,
    paths: Sequence[np.ndarray] = (),
) -> Figure:
    """The reward `values` at the points of `maze_grid(maze, per_cell)` over the free cells of
    `maze`, walls drawn in black, the start (circle) and goal (star) cells marked, and the
    expert's (x, y) `paths` (one (T, 2) array per trajectory) over it."""
    from lwail.envs.maze2d import maze_grid

    points, walls, extent = maze_grid(maze, per_cell)
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.shape != (len(points),):
        raise ValueError(f"{values.shape} reward values, expected ({len(points)},)")
    image = np.where(walls, np.nan, values).reshape(len(maze.grid) * per_cell, -1)
    figure = Figure(figsize=(5.0, 4.4), layout="constrained")
    ax = figure.subplots()
    shown = ax.imshow(image, extent=extent, origin="upper", cmap="viridis")
    rows, cols = len(maze.grid), len(maze.grid[0])
    for r, line in enumerate(maze.grid):
        for c, wall in enumerate(line):
            if wall == 1:
                ax.add_patch(Rectangle((c - cols / 2, rows / 2 - r - 1), 1, 1, color="black"))
    for i, path in enumerate(paths):
        label = "expert path" if i == 0 else None
        ax.plot(path[:, 0], path[:, 1], color="white", lw=1.0, alpha=0.9, label=label)
    start, goal = maze.cell_to_xy(maze.start), maze.cell_to_xy(maze.goal)
    ax.plot(*start, "o", color="white", markeredgecolor="black", label=f"start {maze.start}")
    ax.plot(*goal, "*", color="red", markersize=14, label=f"goal {maze.goal}")
    ax.legend(loc="upper right", fontsize=7)
    ax.set(xlabel="x (m)", ylabel="y (m)")
    ax.set_title(title, fontsize=9)
    figure.colorbar(shown, ax=ax, label="pseudo-reward sigmoid(-f)")
    return figure
