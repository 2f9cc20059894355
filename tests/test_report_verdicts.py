"""The verdicts' three outcomes on constructed score sets: a clear win, a
clear loss, a tie within the equivalence margin and a noisy overlap, each judged as a "beats"
and as a "does not beat" claim; and below 3 seeds a task, per-task signs and no aggregate."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from lwail.report.stats import MARGIN, difference, seeds_to_detect
from lwail.report.tables import Budget
from lwail.report.verdicts import (
    CONTRADICTED,
    FEW,
    INCONCLUSIVE,
    SUPPORTED,
    UNTESTED,
    Comparison,
    Side,
    judge,
)

QUICK = Budget("quick", 200_000)
PAPER = Budget("paper", 1_000_000)
BEATS = Comparison(Side("A"), Side("B"))
NOT_BEATS = Comparison(Side("A"), Side("B"), beats=False)


def runs_of(**rows: dict[str, list[float]]) -> pd.DataFrame:
    """A claim's runs: row -> {task column: final scores, seed by seed}."""
    found = [
        {"row": row, "column": column, "seed": seed, "final": value}
        for row, columns in rows.items()
        for column, values in columns.items()
        for seed, value in enumerate(values)
    ]
    return pd.DataFrame(found)


def two_tasks(a: tuple[float, float], b: tuple[float, float], spread: float) -> pd.DataFrame:
    """Five seeds a task on hopper and walker2d around the given means, spread ± `spread`."""
    offsets = np.array([-1.0, -0.5, 0.0, 0.5, 1.0]) * spread
    return runs_of(
        A={"hopper": list(a[0] + offsets), "walker2d": list(a[1] + offsets)},
        B={"hopper": list(b[0] + offsets), "walker2d": list(b[1] + offsets)},
    )


CLEAR_WIN = two_tasks((100, 80), (50, 30), spread=2)
CLEAR_LOSS = two_tasks((50, 30), (100, 80), spread=2)
TIE = two_tasks((60, 40), (59, 40), spread=1)
"""A better by 1 point on one task: within the 5-point margin."""
NOISY = two_tasks((70, 50), (60, 40), spread=60)
"""A better by 10 on average, seeds spread over 120 points: the interval covers 0 and 5."""


@pytest.mark.parametrize(
    ("runs", "beats", "does_not_beat"),
    [
        (CLEAR_WIN, SUPPORTED, CONTRADICTED),
        (CLEAR_LOSS, CONTRADICTED, SUPPORTED),
        (TIE, INCONCLUSIVE, SUPPORTED),
        (NOISY, INCONCLUSIVE, INCONCLUSIVE),
    ],
    ids=["clear win", "clear loss", "tie within the margin", "noisy overlap"],
)
def test_each_outcome_on_constructed_scores(
    runs: pd.DataFrame, beats: str, does_not_beat: str
) -> None:
    assert judge(BEATS, runs, QUICK, {}).verdict == beats
    assert judge(NOT_BEATS, runs, QUICK, {}).verdict == does_not_beat


def test_a_noisy_overlap_is_not_read_as_no_difference() -> None:
    """Overlapping intervals refute neither claim: the old criterion called this "does not
    beat: holds"."""
    outcome = judge(NOT_BEATS, NOISY, QUICK, {})
    assert outcome.verdict == INCONCLUSIVE
    assert "smallest detectable difference" in outcome.detail
    assert "seeds a task would detect 5 points" in outcome.detail


def test_the_detail_names_n_the_signs_and_the_probability_of_improvement() -> None:
    detail = judge(BEATS, CLEAR_WIN, QUICK, {}).detail
    assert "n = 5 vs 5 seeds a task" in detail
    assert "P(A > B) = 1.00 [1.00, 1.00]" in detail
    assert "hopper +50.0, walker2d +50.0" in detail


def test_below_3_seeds_only_per_task_signs_are_given() -> None:
    """Table 7 at one seed: A ahead on 3 tasks of 4 by a lot, behind on one by a little. No
    aggregate direction is stated, whatever an IQM of the middle two would say."""
    runs = runs_of(
        A={"hopper": [102, 95, 110], "halfcheetah": [0.0], "walker2d": [15], "ant": [-23]},
        B={"hopper": [32], "halfcheetah": [-1.4], "walker2d": [17], "ant": [-28]},
    )
    outcome = judge(BEATS, runs, QUICK, {})
    assert outcome.verdict == FEW and outcome.seeds == (1, 1)
    assert outcome.signs == "ant +5.0, halfcheetah +1.4, hopper +70.3, walker2d \u22122.0"
    assert outcome.brief.startswith("too few seeds to decide (n = 1; ant +5.0")
    assert "agrees" not in outcome.brief and "IQM" not in outcome.detail


def test_untested_without_runs_or_a_common_task() -> None:
    assert judge(BEATS, runs_of(A={"hopper": [1, 2, 3]}), QUICK, {}).verdict == UNTESTED
    elsewhere = runs_of(A={"hopper": [1, 2, 3]}, B={"ant": [1, 2, 3]})
    assert judge(BEATS, elsewhere, QUICK, {}).verdict == UNTESTED


def test_a_number_the_paper_quotes_is_tested_only_at_its_budget() -> None:
    beats = Comparison(Side("LWAIL"), Side("SMODICE"))
    runs = runs_of(LWAIL={"halfcheetah": [30, 31, 32]})
    assert judge(beats, runs, QUICK, {"SMODICE": 23.2}).verdict == UNTESTED
    assert judge(beats, runs, PAPER, {"SMODICE": 23.2}).verdict == SUPPORTED
    assert judge(beats, runs, PAPER, {"SMODICE": 40.0}).verdict == CONTRADICTED
    positive = Comparison(Side("LWAIL", "final"), 0.0)
    assert judge(positive, runs, QUICK, {}).verdict == SUPPORTED  # a plain number: no budget


def test_the_difference_interval_and_the_seeds_it_would_take() -> None:
    a = [np.array([100.0, 101, 102]), np.array([80.0, 81, 82])]
    b = [np.array([50.0, 51, 52]), np.array([30.0, 31, 32])]
    gap = difference(a, b)
    assert gap.value == pytest.approx(50.0) and gap.low < 50.0 < gap.high
    assert gap.improvement == 1.0 and 0 < gap.detectable < MARGIN
    assert difference(b, a).value == pytest.approx(-50.0)
    # The standard error falls as 1/sqrt(n): 4 times the seeds halve the detectable difference.
    assert seeds_to_detect(3, 2 * MARGIN, MARGIN) == 12
    assert seeds_to_detect(3, MARGIN / 2, MARGIN) == 3
