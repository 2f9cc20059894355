"""The report's figures, as matplotlib `Figure`s (no pyplot, no display, no LaTeX).

Learning curves (normalized score vs env step, mean and a std band over seeds, one panel per
task, one line per row), Figures 8 and 9 (pseudo-reward against the true reward per step over
training) and the maze2d reward heat map (section 4.1).
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

if TYPE_CHECKING:
    from lwail.maze2d import Layout

PANEL = (3.4, 2.8)
"""Inches per panel."""
MIN_WIDTH = 7.0
"""Inches: room for a figure's title above a single panel."""
TRUE_COLOR = "tab:gray"


def band(runs: pd.DataFrame, value: str) -> pd.DataFrame:
    """Per step over the runs: mean and sample std (0 where one run) of `value`."""
    stats = runs.dropna(subset=[value]).groupby("step")[value].agg(["mean", "std"])
    return stats.fillna({"std": 0.0}).reset_index()


def _panels(rows: int, columns: int) -> tuple[Figure, np.ndarray]:
    width = max(PANEL[0] * columns, MIN_WIDTH)
    figure = Figure(figsize=(width, PANEL[1] * rows + 0.5), layout="constrained")
    return figure, figure.subplots(rows, columns, squeeze=False)


def _plot_band(
    ax: Axes, stats: pd.DataFrame, label: str, color: str | None = None, style: str = "-"
) -> str:
    """Draw mean and band; return the line's colour."""
    (line,) = ax.plot(stats["step"], stats["mean"], style, label=label, color=color, lw=1.2)
    low, high = stats["mean"] - stats["std"], stats["mean"] + stats["std"]
    ax.fill_between(stats["step"], low, high, color=line.get_color(), alpha=0.2, linewidth=0)
    return line.get_color()


def learning_curves(
    runs: pd.DataFrame,
    rows: Sequence[str],
    columns: Sequence[str],
    title: str,
    paper: pd.DataFrame | None = None,
) -> Figure:
    """Normalized score vs env step per task column, one line per row (mean ± std over seeds);
    the paper's final value, where it has one, as a dashed line of the same colour."""
    figure, axes = _panels(1, len(columns))
    for ax, column in zip(axes[0], columns, strict=True):
        if runs[runs["column"] == column].empty:
            _no_runs(ax)
        for row in rows:
            these = runs[(runs["row"] == row) & (runs["column"] == column)]
            if these.empty:
                continue
            color = _plot_band(ax, band(these, "normalized_score"), row)
            value = _paper_value(paper, row, column)
            if value is not None:
                ax.axhline(value, color=color, linestyle="--", linewidth=0.8)
        ax.set(title=column, xlabel="env step", ylabel="normalized score")
    handles, labels = axes[0][0].get_legend_handles_labels()
    for ax in axes[0][1:]:
        more = ax.get_legend_handles_labels()
        handles += [h for h, lab in zip(*more, strict=True) if lab not in labels]
        labels += [lab for lab in more[1] if lab not in labels]
    if handles:
        figure.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 4))
    dashed = " (dashed: the paper's final value)" if paper is not None else ""
    figure.suptitle(textwrap.fill(title + dashed, width=35 + 55 * len(columns)))
    return figure


def _no_runs(ax: Axes) -> None:
    ax.text(0.5, 0.5, "no complete runs", ha="center", va="center", transform=ax.transAxes)


def _paper_value(paper: pd.DataFrame | None, row: str, column: str) -> float | None:
    if paper is None:
        return None
    match = paper[(paper["row"] == row) & (paper["column"] == column)]["paper_mean"]
    return float(match.iloc[0]) if len(match) and np.isfinite(match.iloc[0]) else None


def correlation(stats_a: pd.DataFrame, stats_b: pd.DataFrame) -> float:
    """Pearson r between two mean curves over their common steps (NaN if under 3 steps)."""
    both = stats_a.merge(stats_b, on="step").dropna()
    if len(both) < 3:
        return float("nan")
    return float(np.corrcoef(both["mean_x"], both["mean_y"])[0, 1])


def pseudo_reward_figure(
    variants: Sequence[tuple[str, pd.DataFrame, str]], columns: Sequence[str], title: str
) -> Figure:
    """One row of panels per variant (label, its runs, the pseudo-reward column), one panel per
    task: the pseudo-reward (left axis) and the true reward per step (right axis) over training,
    each mean ± std over seeds, with their correlation r in the panel's title."""
    figure, axes = _panels(len(variants), len(columns))
    for (label, runs, value), axes_row in zip(variants, axes, strict=True):
        for ax, column in zip(axes_row, columns, strict=True):
            these = runs[runs["column"] == column]
            pseudo, true = band(these, value), band(these, "true_reward_per_step")
            _plot_band(ax, pseudo, value, "tab:blue")
            twin = ax.twinx()
            _plot_band(twin, true, "true reward per step", TRUE_COLOR, "--")
            if column == columns[0]:
                ax.legend(handles=[*ax.get_lines(), *twin.get_lines()], fontsize=7)
            ax.set(xlabel="env step", ylabel=value)
            twin.set_ylabel("true reward per step", color=TRUE_COLOR)
            ax.set_title(f"{column}: {label}, r = {correlation(pseudo, true):.2f}", fontsize=9)
    figure.suptitle(title)
    return figure


def maze_grid(maze: Layout, per_cell: int) -> tuple[np.ndarray, np.ndarray, tuple[float, ...]]:
    """Cell-centred (x, y) sample points over the whole maze in PointMaze metres: the points as
    (H*W, 2), whether each lies in a wall (H*W,), and the image extent (left, right, bottom,
    top)."""
    rows, cols = len(maze.grid), len(maze.grid[0])
    xs = (np.arange(cols * per_cell) + 0.5) / per_cell - cols / 2
    ys = rows / 2 - (np.arange(rows * per_cell) + 0.5) / per_cell
    x, y = np.meshgrid(xs, ys)
    points = np.stack([x.ravel(), y.ravel()], axis=1)
    row_index = np.floor(rows / 2 - points[:, 1]).astype(int)
    col_index = np.floor(points[:, 0] + cols / 2).astype(int)
    walls = np.asarray(maze.grid)[row_index, col_index] == 1
    return points, walls, (-cols / 2, cols / 2, -rows / 2, rows / 2)


def reward_heatmap(
    reward: Callable[[np.ndarray], np.ndarray], maze: Layout, title: str, per_cell: int = 12
) -> Figure:
    """`reward(points (N, 2) of (x, y)) -> (N,)` over the free cells of `maze`, walls drawn in
    black, the start (circle) and goal (star) cells marked."""
    points, walls, extent = maze_grid(maze, per_cell)
    values = np.asarray(reward(points), dtype=float).reshape(-1)
    if values.shape != (len(points),):
        raise ValueError(f"reward returned {values.shape}, expected ({len(points)},)")
    image = np.where(walls, np.nan, values).reshape(len(maze.grid) * per_cell, -1)
    figure = Figure(figsize=(6.0, 5.2), layout="constrained")
    ax = figure.subplots()
    shown = ax.imshow(image, extent=extent, origin="upper", cmap="viridis")
    rows, cols = len(maze.grid), len(maze.grid[0])
    for r, line in enumerate(maze.grid):
        for c, wall in enumerate(line):
            if wall == 1:
                ax.add_patch(Rectangle((c - cols / 2, rows / 2 - r - 1), 1, 1, color="black"))
    start, goal = maze.cell_to_xy(maze.start), maze.cell_to_xy(maze.goal)
    ax.plot(*start, "o", color="white", markeredgecolor="black", label=f"start {maze.start}")
    ax.plot(*goal, "*", color="red", markersize=14, label=f"goal {maze.goal}")
    ax.legend(loc="upper right", fontsize=8)
    ax.set(title=title, xlabel="x (m)", ylabel="y (m)")
    figure.colorbar(shown, ax=ax, label="pseudo-reward")
    return figure
