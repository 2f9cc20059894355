"""Small-sample statistics, with the rules the whole report follows.

- A run's score is its final score (`frame.FINAL_EVALS`); a cell's runs are its seeds.
- Below MIN_SEEDS seeds a cell shows each seed's value and no interval ("n/a"): two points
  give a standard deviation, not an uncertainty one can act on.
- The aggregate over a row's tasks is rliable's interquartile mean (IQM) with a stratified
  bootstrap interval (each task's runs resampled within the task), over the seeds every task
  has. With at most 3 scores the
  25% trim removes nothing, so it is named what it then is: a mean.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import trim_mean

MIN_SEEDS = 3
"""Seeds every task of a comparison needs before an interval is drawn or a claim judged."""
BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95
TRIM = 0.25
"""The IQM's trim on each side."""


@dataclass(frozen=True)
class Aggregate:
    """The IQM of some runs' scores pooled over tasks, and its interval where there is one."""

    value: float
    name: str
    """'IQM', or 'mean' when the trim removes nothing (at most 3 scores)."""
    runs: int
    tasks: int
    low: float | None
    high: float | None
    """The CONFIDENCE interval, None unless every task has MIN_SEEDS runs."""

    @property
    def has_interval(self) -> bool:
        return self.low is not None and self.high is not None


def iqm_interval(
    groups: Sequence[np.ndarray], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """(IQM, low, high): the interquartile mean of all scores pooled and its CONFIDENCE
    percentile interval under rliable's stratified bootstrap (each task's runs resampled with
    replacement within the task). `groups` holds one array of run scores per task."""
    rng = np.random.default_rng(seed)
    point = float(trim_mean(np.concatenate(groups), TRIM))
    samples = np.concatenate([g[rng.integers(0, len(g), (reps, len(g)))] for g in groups], axis=1)
    boot = trim_mean(samples, TRIM, axis=1)
    tail = 50.0 * (1.0 - CONFIDENCE)
    low, high = np.percentile(boot, [tail, 100.0 - tail])
    return point, float(low), float(high)


def aggregate(groups: Sequence[np.ndarray]) -> Aggregate:
    """`groups`: one non-empty array of run scores per task, in seed order. Every task weighs
    the same: a task with more runs than another contributes its first ones only, the seeds
    every task has (rliable's IQM is over a runs x tasks matrix; pooling every run would let
    the task with the most seeds decide the aggregate)."""
    seeds = min(len(g) for g in groups)
    groups = [g[:seeds] for g in groups]
    runs = sum(len(g) for g in groups)
    name = "IQM" if int(TRIM * runs) > 0 else "mean"
    if min(len(g) for g in groups) < MIN_SEEDS:
        value = float(trim_mean(np.concatenate(groups), TRIM))
        return Aggregate(value, name, runs, len(groups), None, None)
    value, low, high = iqm_interval(groups)
    return Aggregate(value, name, runs, len(groups), low, high)


MARGIN = 5.0
"""The equivalence margin, in D4RL-normalized points: a "does not beat" claim is supported when
the whole interval of A - B lies below it (A is not better by a margin that matters), and
contradicted when the whole interval lies above it."""
POWER_Z = 2.8
"""z(0.975) + z(0.80): a difference of 2.8 standard errors is found 80% of the time by a
two-sided 95% interval (the usual minimum detectable effect)."""


def _iqm(samples: Sequence[np.ndarray], axis: int = -1) -> np.ndarray:
    """The IQM of the samples pooled along `axis` (scipy.stats.bootstrap's vectorized form)."""
    return trim_mean(np.concatenate(samples, axis=axis), TRIM, axis=axis)


def _improvement(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """rliable's P(X_a > X_b) on one task: the share of (a run, b run) pairs that a wins, ties
    counting half; `a` (..., n), `b` (..., m)."""
    x, y = a[..., :, None], b[..., None, :]
    return ((x > y) + 0.5 * (x == y)).mean(axis=(-2, -1))


@dataclass(frozen=True)
class Difference:
    """IQM(A) - IQM(B) over tasks with its stratified-bootstrap interval, rliable's average
    probability of improvement P(A > B) with its interval, and the smallest difference these
    runs could detect."""

    value: float
    low: float
    high: float
    detectable: float
    """POWER_Z bootstrap standard errors of the difference."""
    improvement: float | None
    improvement_low: float | None
    improvement_high: float | None
    """None against a fixed number."""


def difference(
    mine: Sequence[np.ndarray],
    theirs: Sequence[np.ndarray] | float,
    reps: int = BOOTSTRAP_REPS,
    seed: int = 0,
) -> Difference:
    """A's and B's run scores per task (the same tasks, in the same order, at least 2 runs
    each), or B a fixed number. The two sides are independent runs, so each task's runs of each
    side are resampled on their own (rliable's stratified bootstrap; `scipy.stats.bootstrap`
    with one sample per task and side). Each side keeps the seeds all its tasks have, so that
    every task weighs the same."""
    from scipy.stats import bootstrap

    tasks = len(mine)
    mine = [g[: min(len(x) for x in mine)] for g in mine]
    settings = {
        "n_resamples": reps,
        "vectorized": True,
        "method": "percentile",
        "confidence_level": CONFIDENCE,
        "rng": np.random.default_rng(seed),
    }
    if not isinstance(theirs, Sequence):
        fixed = float(theirs)
        shift = bootstrap(mine, lambda *a, axis: _iqm(a, axis) - fixed, **settings)
        point = float(_iqm(mine)) - fixed
        return _difference(point, shift, None)
    theirs = [g[: min(len(x) for x in theirs)] for g in theirs]
    samples = [*mine, *theirs]

    def gap(*s: np.ndarray, axis: int) -> np.ndarray:
        return _iqm(s[:tasks], axis) - _iqm(s[tasks:], axis)

    def wins(*s: np.ndarray, axis: int) -> np.ndarray:
        per_task = [_improvement(s[i], s[tasks + i]) for i in range(tasks)]
        return np.mean(per_task, axis=0)

    shift = bootstrap(samples, gap, **settings)
    improvement = bootstrap(samples, wins, **settings)
    point = float(_iqm(mine)) - float(_iqm(theirs))
    wins_point = float(np.mean([_improvement(a, b) for a, b in zip(mine, theirs, strict=True)]))
    return _difference(point, shift, (wins_point, improvement))


def _difference(point: float, shift: Any, improvement: tuple[float, Any] | None) -> Difference:
    low, high = shift.confidence_interval
    detectable = POWER_Z * float(shift.standard_error)
    if improvement is None:
        return Difference(point, float(low), float(high), detectable, None, None, None)
    value, result = improvement
    p_low, p_high = result.confidence_interval
    return Difference(
        point, float(low), float(high), detectable, value, float(p_low), float(p_high)
    )


def seeds_to_detect(seeds: int, detectable: float, target: float) -> int:
    """Seeds a task (on each side) for the detectable difference to shrink to `target`: the
    standard error falls as 1/sqrt(seeds)."""
    return max(seeds, math.ceil(seeds * (detectable / target) ** 2))
