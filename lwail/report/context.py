"""Longer runs behind a grid's own: at the demo's 30k env steps learning has only begun, so the
demo's report draws the committed quick-scale runs of the same methods on the same task behind
its curves (`lwail report --context results/quick`), and says in a sentence, from those runs,
where the grid's first row goes next.

A longer run stands behind a grid's row when it has the row's method and setting (the method
and the setting keys where it departs from the defaults, `lwail.report.cells.setting_label`),
runs on one of its tasks and had a larger budget than the grid's runs; one run per seed, the
first folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from lwail.paths import relative_to_cwd
from lwail.report.cells import with_settings
from lwail.report.frame import BATCH_STEPS, counted, final_scores, load_results
from lwail.report.tables import Budget, budgets, steps_text

MATCH = ["method", "setting", "task"]


@dataclass(frozen=True)
class Context:
    """A results folder whose longer runs stand behind the grids' own."""

    folder: Path
    """As the report names it: relative to the working directory, if inside it."""
    frame: pd.DataFrame
    """Its runs (`load_results`)."""


def load_context(folder: Path) -> Context:
    frame = load_results(folder)
    return Context(relative_to_cwd(folder), frame)


def longer_runs(context: pd.DataFrame, mine: pd.DataFrame, budget: Budget) -> pd.DataFrame:
    """The evaluation rows of the runs of `context` (a results frame, `load_results`) that stand
    behind `mine` (one grid's final scores at `budget`, with `row` and `setting`), each labelled
    with the row of `mine` it stands behind: for each row and task, the runs at the largest
    budget above `budget` that `context` holds."""
    evaluations = counted(context).drop(columns="row")
    if evaluations.empty:
        return evaluations.assign(row=[])
    scores = with_settings(final_scores(context))
    rows = mine.drop_duplicates(MATCH)[[*MATCH, "row"]]
    longer = (
        scores[scores["budget"] > (budget.steps or 0)].drop(columns="row").merge(rows, on=MATCH)
    )
    longest = longer[
        longer["budget"] == longer.groupby(["row", "column"])["budget"].transform("max")
    ]
    chosen = longest.sort_values("run").drop_duplicates(["row", "column", "seed"])
    return evaluations.merge(chosen[["run", "row"]], on="run").sort_values(["run", "step"])


def after_budget(longer: pd.DataFrame, lead: str, budget: Budget) -> str:
    """What `longer` (from `longer_runs`) shows after `budget`, a sentence or two per task
    column: where row `lead` stands at that budget and at the end, and from which evaluation on
    it stays above each other row's final score (over its seeds, the mean of their final
    scores). Empty where the lead row has no longer run, or counts gradient batches (BC's
    steps), which no env-step budget measures."""
    sentences = []
    scores = final_scores(longer)
    for column, here in longer.groupby("column", sort=True):
        ahead = here[here["row"] == lead]
        if ahead.empty or set(ahead["method"]) & set(BATCH_STEPS):
            continue
        curve = ahead.groupby("step")["normalized_score"].mean()
        finals = scores[scores["column"] == column].groupby("row")["final"].mean()
        seeds = sorted(int(s) for s in ahead["seed"].unique())
        long = budgets(ahead)[0]
        before = curve[curve.index <= (budget.steps or 0)]
        start = f"{before.iloc[-1]:.1f} at {steps_text(before.index[-1])} " if len(before) else ""
        passes = [_overtakes(curve, row, finals[row]) for row in finals.index if row != lead]
        sentences.append(
            f"After {steps_text(budget.steps)} env steps: in the {long.scale}-scale runs of "
            f"these methods on {column} ({long.short} env steps, seed"
            f"{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))}), {lead} goes from "
            f"{start}to a final score of {finals[lead]:.1f}"
            + (f"; it is {', and '.join(passes)}." if passes else ".")
        )
    return " ".join(sentences)


def _overtakes(curve: pd.Series, row: str, final: float) -> str:
    """When `curve` (score by step) rises above `final` for good: the first evaluation after the
    last one at or below it."""
    below = curve.index[curve <= final]
    if len(below) and below[-1] == curve.index[-1]:
        return f"still below {row}'s final score ({final:.1f}) at the end"
    after = curve.index[curve.index > below[-1]] if len(below) else curve.index
    return f"above {row}'s final score ({final:.1f}) for good from {steps_text(after[0])} env steps"
