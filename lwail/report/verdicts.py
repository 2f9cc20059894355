"""A verdict on each of the paper's claims: each table's and figure's claim in one line (CLAIMS),
as comparisons between its rows (or against a number), judged on our runs at each budget they
ran at, under one criterion (CRITERION, which the report prints as it stands here). A claim
takes the weakest of its comparisons' verdicts (VERDICTS, strongest first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from lwail.report.paper import PaperTable
from lwail.report.stats import (
    CONFIDENCE,
    MARGIN,
    MIN_SEEDS,
    POWER_Z,
    Difference,
    difference,
    seeds_to_detect,
)
from lwail.report.tables import Budget, at_budget, budgets, steps_text

SUPPORTED, CONTRADICTED, INCONCLUSIVE = "supported", "contradicted", "inconclusive"
FEW, UNTESTED = "too few seeds to decide", "untested"
VERDICTS = (SUPPORTED, UNTESTED, INCONCLUSIVE, FEW, CONTRADICTED)
"""From the strongest to the weakest: a claim takes the weakest of its comparisons'."""
CRITERION = (
    "A comparison uses the tasks where both sides have runs, and rests on the difference "
    f"A - B of the two sides' IQMs over those tasks, with its {CONFIDENCE:.0%} interval from "
    "rliable's stratified bootstrap (each task's runs of each side resampled on their own). "
    "\u201cA beats B\u201d is supported when the whole interval lies above 0, contradicted "
    "when it lies at or below 0, else inconclusive. \u201cA does not beat B\u201d is a claim "
    f"that A is not better by more than the equivalence margin of {MARGIN:g} normalized points: "
    f"supported when the whole interval lies below +{MARGIN:g}, contradicted when it lies "
    f"above, else inconclusive. Overlapping intervals are never read as evidence of no "
    f"difference. Beside it: the probability of improvement P(A > B) with its interval, and "
    f"the smallest difference the runs could detect ({POWER_Z:g} bootstrap standard errors: "
    f"found 80% of the time). Below {MIN_SEEDS} seeds a task on either side there is no "
    "aggregate and no direction: \u201ctoo few seeds to decide\u201d, with each task's sign "
    "of A - B alone. No runs on a side, or a number the paper quotes from another paper "
    "against ours at fewer env steps than the paper's 1M: \u201cuntested\u201d. A claim takes "
    "the weakest verdict of its comparisons "
    f"(from the strongest: {', '.join(VERDICTS)})."
)


@dataclass(frozen=True)
class Side:
    """One side of a comparison: a row of the claim's table or figure, and the per-run value
    compared (a `final_scores` column: the final score, or a correlation)."""

    row: str
    metric: str = "final"
    label: str = ""
    """How the verdict names it (default: the row)."""

    @property
    def name(self) -> str:
        return self.label or self.row


@dataclass(frozen=True)
class Comparison:
    a: Side
    b: Side | float
    """A row, or a fixed number (Figure 8's r = 0)."""
    beats: bool = True
    """True: the claim is that `a` beats `b`; False: that `a` does not beat `b`."""


@dataclass(frozen=True)
class Claim:
    suite: str
    text: str
    comparisons: tuple[Comparison, ...]

    @property
    def title(self) -> str:
        """'table5' -> 'Table 5'."""
        kind = self.suite.rstrip("0123456789")
        return f"{kind.capitalize()} {self.suite[len(kind) :]}"


def _beats(a: str, *others: str) -> tuple[Comparison, ...]:
    return tuple(Comparison(Side(a), Side(b)) for b in others)


WITH_SIGMOID = Side("LWAIL", "r_pseudo_reward", "r with sigmoid")
CLAIMS = (
    Claim(
        "table4",
        "one expert trajectory is enough: 5 trajectories or the whole dataset do not beat it",
        (
            Comparison(Side("5 trajectories"), Side("1 trajectory"), beats=False),
            Comparison(Side("All expert dataset"), Side("1 trajectory"), beats=False),
        ),
    ),
    Claim(
        "table5",
        "ICVF beats PW-DICE, CURL and no embedding",
        _beats("LWAIL", "PW-DICE", "CURL", "No Embedding"),
    ),
    Claim(
        "table6",
        "subsampled demonstrations do not hurt LWAIL, which beats WDAIL and IQ-Learn on them",
        (
            Comparison(Side("LWAIL"), Side("LWAIL_subsample"), beats=False),
            *_beats("LWAIL_subsample", "WDAIL_subsample", "IQlearn_subsample"),
        ),
    ),
    Claim(
        "table7", "TD3 beats PPO as LWAIL's learner", _beats("LWAIL+TD3 (original)", "LWAIL+PPO")
    ),
    Claim(
        "table8",
        "on the same ICVF embedding, LWAIL beats WDAIL, IQ-Learn and GAIL",
        _beats("LWAIL", "WDAIL+ICVF", "IQlearn+ICVF", "GAIL+ICVF"),
    ),
    Claim(
        "table9",
        "under mismatched dynamics LWAIL beats SMODICE, SAIL and ORIL (numbers the paper quotes)",
        _beats("LWAIL", "SMODICE", "SAIL", "ORIL"),
    ),
    Claim(
        "table10",
        "a sigmoid on the true reward does not help TD3",
        (Comparison(Side("TD3+Sigmoid reward"), Side("TD3"), beats=False),),
    ),
    Claim(
        "figure8",
        "with the sigmoid, the pseudo-reward tracks the true reward (Pearson r over training "
        "> 0), and more closely than without it",
        (
            Comparison(WITH_SIGMOID, 0.0),
            Comparison(WITH_SIGMOID, Side("LWAIL", "r_pseudo_reward_raw", "r without sigmoid")),
        ),
    ),
    Claim(
        "figure9",
        "with ICVF, the pseudo-reward tracks the true reward more closely than without "
        "(its stability is not measured here)",
        (
            Comparison(
                Side("LWAIL", "r_pseudo_reward", "r with ICVF"),
                Side("No Embedding", "r_pseudo_reward", "r without ICVF"),
            ),
        ),
    ),
)


@dataclass(frozen=True)
class Outcome:
    """A comparison's verdict at one budget, with what it rests on."""

    comparison: str
    """'LWAIL beats CURL'."""
    verdict: str
    detail: str
    signs: str = ""
    """Each task's sign of A - B: 'hopper +, ant -'."""
    seeds: tuple[int, int] | None = None
    """The fewest seeds a task on each side."""

    @property
    def brief(self) -> str:
        """'too few seeds to decide (n = 1; hopper +, ant -)'."""
        if self.verdict != FEW or self.seeds is None:
            return self.verdict
        return f"{self.verdict} (n = {min(self.seeds)}; {self.signs})"


@dataclass(frozen=True)
class Verdict:
    """A claim's verdict at one budget (None: no run fills its cells)."""

    claim: Claim
    budget: Budget | None
    outcomes: tuple[Outcome, ...]

    @property
    def verdict(self) -> str:
        if not self.outcomes:
            return UNTESTED
        return max((o.verdict for o in self.outcomes), key=VERDICTS.index)


def _groups(runs: pd.DataFrame, side: Side) -> dict[str, np.ndarray]:
    """The side's per-run values by task column, in seed order (columns without a value left
    out)."""
    mine = runs[runs["row"] == side.row].dropna(subset=[side.metric]).sort_values("seed")
    return {c: g.to_numpy(dtype=float) for c, g in mine.groupby("column")[side.metric]}


def task_signs(mine: dict[str, np.ndarray], theirs: dict[str, np.ndarray] | float) -> str:
    """Each task's sign of mean(A) - mean(B), with the difference: 'hopper + (70.1)'."""
    parts = []
    for column in mine:
        other = theirs if isinstance(theirs, float) else float(np.mean(theirs[column]))
        gap = float(np.mean(mine[column])) - other
        sign = "+" if gap > 0 else "\u2212" if gap < 0 else "0"
        parts.append(f"{column} {sign}{abs(gap):.1f}")
    return ", ".join(parts)


def decide(gap: Difference, beats: bool) -> str:
    """A claim's verdict from the interval of A - B (CRITERION)."""
    if beats:
        if gap.low > 0:
            return SUPPORTED
        return CONTRADICTED if gap.high <= 0 else INCONCLUSIVE
    if gap.high < MARGIN:
        return SUPPORTED
    return CONTRADICTED if gap.low > MARGIN else INCONCLUSIVE


def _interval_text(gap: Difference, metric: str, seeds: int) -> str:
    """'A - B = +49.8 [48.5, 51.0]; P(A > B) = 1.00 [1.00, 1.00]; detectable: 1.8; ...'."""
    parts = [f"A \u2212 B = {gap.value:+.2f} [{gap.low:+.2f}, {gap.high:+.2f}]"]
    if gap.improvement is not None:
        parts.append(
            f"P(A > B) = {gap.improvement:.2f} [{gap.improvement_low:.2f}, "
            f"{gap.improvement_high:.2f}]"
        )
    parts.append(f"smallest detectable difference {gap.detectable:.2f}")
    if metric == "final" and gap.detectable > MARGIN:
        needed = seeds_to_detect(seeds, gap.detectable, MARGIN)
        parts.append(f"about {needed} seeds a task would detect {MARGIN:g} points")
    return "; ".join(parts)


def judge(
    comparison: Comparison, runs: pd.DataFrame, budget: Budget, quoted: dict[str, float]
) -> Outcome:
    """One comparison on the runs of the claim's table at `budget` (columns row, column, seed
    and the metrics). `quoted`: the paper's numbers of its rows that nothing here runs."""
    a, b = comparison.a, comparison.b
    b_name = b.name if isinstance(b, Side) else f"{b:g}"
    said = f"{a.name} {'beats' if comparison.beats else 'does not beat'} {b_name}"

    if isinstance(b, Side) and b.row in quoted:
        if not budget.comparable:
            why = (
                f"{b.name}'s {quoted[b.row]:.2f} is quoted from another paper; ours ran "
                f"{budget.short} env steps, not the paper's 1M"
            )
            return Outcome(said, UNTESTED, why)
        b = quoted[b.row]
    mine = _groups(runs, a)
    if not mine:
        return Outcome(said, UNTESTED, f"no runs of {a.name}")
    theirs: dict[str, np.ndarray] | float
    if isinstance(b, Side):
        theirs = _groups(runs, b)
        if not theirs:
            return Outcome(said, UNTESTED, f"no runs of {b.name}")
        columns = [c for c in sorted(mine) if c in theirs]
        if not columns:
            return Outcome(said, UNTESTED, f"no task with runs of both {a.name} and {b_name}")
        theirs = {c: theirs[c] for c in columns}
        seeds = (min(len(mine[c]) for c in columns), min(len(theirs[c]) for c in columns))
    else:
        theirs, columns = float(b), sorted(mine)
        seeds = (min(len(mine[c]) for c in columns),) * 2
    mine = {c: mine[c] for c in columns}
    signs = task_signs(mine, theirs)
    sides = f"A = {a.name}, B = {b_name}; n = {seeds[0]} vs {seeds[1]} seeds a task"
    if min(seeds) < MIN_SEEDS:
        detail = (
            f"{sides}. No aggregate and no direction below {MIN_SEEDS} seeds a task on both "
            "sides (the paper ran 5): each task's sign of A \u2212 B alone, under the verdict."
        )
        return Outcome(said, FEW, detail, signs, seeds)
    other = [theirs[c] for c in columns] if isinstance(theirs, dict) else theirs
    gap = difference([mine[c] for c in columns], other)
    measured = _interval_text(gap, a.metric, min(seeds))
    detail = f"{sides}; {measured}; each task's A \u2212 B: {signs}"
    return Outcome(said, decide(gap, comparison.beats), detail, signs, seeds)


def verdicts(filled: pd.DataFrame, quoted: dict[str, dict[str, float]]) -> list[Verdict]:
    """Every claim at every budget its table's runs ran at, or once, untested, where none did.
    `filled`: the runs in the paper's cells (`cells.one_per_seed`), with their per-run metrics;
    `quoted`: per table, the paper's numbers of the rows it does not run."""
    found = []
    for claim in CLAIMS:
        mine = filled[filled["suite"] == claim.suite]
        here = budgets(mine)
        if not here:
            found.append(Verdict(claim, None, ()))
        for budget in here:
            runs = at_budget(mine, budget)
            known = quoted.get(claim.suite, {})
            outcomes = tuple(judge(c, runs, budget, known) for c in claim.comparisons)
            found.append(Verdict(claim, budget, outcomes))
    return found


def quoted_numbers(paper: dict[str, PaperTable]) -> dict[str, dict[str, float]]:
    """Per table, the paper's numbers of the rows nothing here runs (`paper_only` in its suite:
    Table 9's SMODICE, SAIL and ORIL, quoted from the SMODICE paper), averaged over the table's
    task columns (Table 9 has one)."""
    from lwail.report.cells import paper_grids

    found = {}
    for name, table in paper.items():
        only = [row.label for row in paper_grids()[name].rows if row.paper_only]
        values = table.values[table.values["row"].isin(only)]
        values = values[values["column"].isin(table.columns)]
        found[name] = values.groupby("row")["paper_mean"].mean().astype(float).to_dict()
    return found


def budget_text(budget: Budget | None) -> str:
    return "no runs" if budget is None else f"{budget.scale}, {steps_text(budget.steps)}"
