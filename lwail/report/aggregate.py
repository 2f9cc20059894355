"""rliable's figures for the paper's main comparisons (Agarwal et al., 2021): score
distributions (performance profiles), the probability of improvement P(A > B), and
sample-efficiency curves (the IQM over tasks at each env step), each with a stratified-bootstrap
band (each task's runs resampled on their own, as `lwail.report.stats` does).

rliable itself is not installed here (its `library` does not import beside pandas 3), so its
three estimators are written out below with numpy and scipy, as its `metrics.py` defines them.
With one run on a task, that task's resamples are all the same run: a band shows only the
spread the seeds allow, and at one seed a task there is none (the captions say so).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter
from scipy.stats import trim_mean

from lwail.report.figures import SCORE_LABEL, WIDTH, row_style, steps_label
from lwail.report.stats import BOOTSTRAP_REPS, CONFIDENCE, TRIM

MAIN_ROWS = (
    ("table5", "LWAIL"),
    ("table5", "PW-DICE"),
    ("table5", "CURL"),
    ("table5", "No Embedding"),
    ("table8", "WDAIL+ICVF"),
    ("table8", "IQlearn+ICVF"),
    ("table8", "GAIL+ICVF"),
    ("table7", "LWAIL+PPO"),
)
"""The rows of the paper's main claims (Tables 5, 7 and 8): LWAIL and what it is said to beat."""
STEP_GRID = 10_000
"""Sample-efficiency curves are read at every STEP_GRID env steps (each run interpolated)."""


def _resample(groups: Sequence[np.ndarray], reps: int, seed: int = 0) -> list[np.ndarray]:
    """rliable's stratified bootstrap: per task, `reps` resamples (reps, runs, ...) of its runs."""
    rng = np.random.default_rng(seed)
    return [g[rng.integers(0, len(g), (reps, len(g)))] for g in groups]


def _band(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tail = 50.0 * (1.0 - CONFIDENCE)
    low, high = np.percentile(samples, [tail, 100.0 - tail], axis=0)
    return low, high


def profile(groups: Sequence[np.ndarray], taus: np.ndarray) -> np.ndarray:
    """rliable's run-score distribution: at each tau, the share of runs scoring above it,
    averaged over tasks (each task weighs the same)."""
    return np.mean([(g[..., None] > taus).mean(axis=-2) for g in groups], axis=0)


def main_rows(filled: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The runs of MAIN_ROWS at the first budget that has them, by row label."""
    found = {}
    for suite, row in MAIN_ROWS:
        runs = filled[(filled["suite"] == suite) & (filled["row"] == row)]
        if not runs.empty and row not in found:
            found[row] = runs
    return found


def task_groups(runs: pd.DataFrame, tasks: Sequence[str], value: str = "final") -> list[np.ndarray]:
    return [runs[runs["column"] == t].sort_values("seed")[value].to_numpy(float) for t in tasks]


def common_tasks(rows: dict[str, pd.DataFrame]) -> list[str]:
    """The task columns every row has runs on."""
    sets = [set(r["column"]) for r in rows.values()]
    return sorted(set.intersection(*sets)) if sets else []


def profiles_figure(rows: dict[str, pd.DataFrame], tasks: Sequence[str]) -> Figure:
    """Each row's score distribution over `tasks`, with its bootstrap band."""
    taus = np.linspace(-50, 130, 181)
    figure = Figure(figsize=(WIDTH * 0.6, 2.6), layout="constrained")
    ax = figure.subplots()
    for index, (row, runs) in enumerate(rows.items()):
        style = row_style(index)
        groups = task_groups(runs, tasks)
        curve = profile(groups, taus)
        low, high = _band(profile(_resample(groups, BOOTSTRAP_REPS), taus))
        ax.plot(taus, curve, ls=style["style"], color=style["color"], label=row, lw=1.1)
        ax.fill_between(taus, low, high, color=style["color"], alpha=0.15, lw=0)
    ax.set(
        xlabel="D4RL-normalized score \u03c4 (0 random, 100 expert)",
        ylabel="share of runs scoring above \u03c4",
        ylim=(0, 1),
    )
    ax.legend(fontsize=6, ncols=2)
    return figure


def improvement(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> float | np.ndarray:
    """rliable's average probability of improvement: per task, the share of (a, b) run pairs
    that a wins (ties half), averaged over tasks."""
    per_task = []
    for x, y in zip(a, b, strict=True):
        wins = (x[..., :, None] > y[..., None, :]) + 0.5 * (x[..., :, None] == y[..., None, :])
        per_task.append(wins.mean(axis=(-2, -1)))
    return np.mean(per_task, axis=0)


def improvement_figure(rows: dict[str, pd.DataFrame], tasks: Sequence[str]) -> Figure | None:
    """P(LWAIL > B) for each other main row, with its interval where every task has at least
    2 seeds on both sides; a hollow point without one."""
    lead = next(iter(rows), None)
    others = [r for r in rows if r != lead]
    if lead is None or not others:
        return None
    figure = Figure(figsize=(WIDTH * 0.5, 0.4 + 0.28 * len(others)), layout="constrained")
    ax = figure.subplots()
    mine = task_groups(rows[lead], tasks)
    for y, other in enumerate(others):
        theirs = task_groups(rows[other], tasks)
        point = float(improvement(mine, theirs))
        if min(len(g) for g in [*mine, *theirs]) >= 2:
            low, high = _band(improvement(_resample(mine, 2000, 1), _resample(theirs, 2000, 2)))
            ax.errorbar(point, y, xerr=[[point - low], [high - point]], fmt="o", color="C0")
        else:
            ax.plot(point, y, "o", mfc="none", color="C0")
    ax.axvline(0.5, color="gray", lw=0.6, ls=":")
    ax.set_yticks(range(len(others)), [f"{lead} > {o}" for o in others])
    ax.set(xlim=(0, 1), xlabel="probability of improvement P(A > B)")
    return figure


def efficiency_figure(
    curves: pd.DataFrame, rows: dict[str, pd.DataFrame], tasks: Sequence[str]
) -> Figure:
    """Each row's IQM over tasks and runs of the normalized score at each env step (runs read at
    every STEP_GRID steps), with its bootstrap band."""
    figure = Figure(figsize=(WIDTH * 0.6, 2.6), layout="constrained")
    ax = figure.subplots()
    budget = int(max(r["budget"].max() for r in rows.values()))
    grid = np.arange(0, budget + 1, STEP_GRID)
    for index, (row, runs) in enumerate(rows.items()):
        style = row_style(index)
        groups = []
        for task in tasks:
            these = runs[runs["column"] == task].sort_values("seed")["run"]
            read = [
                np.interp(grid, c["step"], c["normalized_score"])
                for c in (curves[curves["run"] == run].sort_values("step") for run in these)
            ]
            groups.append(np.asarray(read))
        pooled = np.concatenate(groups)
        iqm = trim_mean(pooled, TRIM, axis=0)
        boot = np.concatenate(_resample(groups, 1000), axis=1)
        low, high = _band(trim_mean(boot, TRIM, axis=1))
        ax.plot(grid, iqm, ls=style["style"], color=style["color"], label=row, lw=1.1)
        ax.fill_between(grid, low, high, color=style["color"], alpha=0.15, lw=0)
    ax.set_xlim(0, budget)
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: steps_label(x)))
    ax.set(xlabel="env step", ylabel=f"IQM {SCORE_LABEL}")
    ax.legend(fontsize=6, ncols=2)
    return figure
