"""The benchmarks' stopwatch: sections count for exactly the steps its window counts."""

from __future__ import annotations

import time

from lwail.fast.profiling import Stopwatch


def test_sections_count_only_the_window_s_steps():
    watch = Stopwatch(enabled=True, start_at=3)
    for step in range(1, 7):  # steps 3, 4 and 5 are timed; 6 has no step call after it
        watch.step(step)
        with watch("work"):
            time.sleep(0.02 if step < 6 else 0.3)
    assert watch.steps == 3
    assert 0.06 <= watch.totals["work"] <= watch.elapsed < 0.25


def test_a_disabled_watch_times_nothing():
    watch = Stopwatch()
    for step in range(1, 4):
        watch.step(step)
        with watch("work"):
            pass
    assert watch.steps == 0 and not watch.totals
