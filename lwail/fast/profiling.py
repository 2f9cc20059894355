"""Where a training loop's time goes: named wall-clock sections, free when switched off."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager


class Stopwatch:
    """`with watch("env"): ...` adds the block's wall time to the "env" total while measuring.

    Disabled (the default for training), a section costs one attribute check. Enabled, it
    measures from env step `start_at` on (after warm-up phases), and `elapsed`/`steps` give
    the window's wall time and step count. A step's sections join `totals` when the next step
    begins, so the totals cover the window's steps and only those: the last step, which ends
    with no `step` call after it, counts in neither.
    """

    def __init__(self, enabled: bool = False, start_at: int = 0) -> None:
        self.enabled = enabled
        self.start_at = start_at
        self.measuring = enabled and start_at <= 0
        self.totals: dict[str, float] = defaultdict(float)
        self.current: dict[str, float] = defaultdict(float)
        self.window_start = self.window_end = time.perf_counter()
        self.steps = 0

    def step(self, step: int) -> None:
        """Called by the loop before env step `step`: the window is whole steps, evaluations
        after the last step excluded."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if step == self.start_at:
            self.measuring = True
            self.window_start = now
        elif self.measuring:
            self.steps += 1
            for section, seconds in self.current.items():
                self.totals[section] += seconds
        self.current.clear()
        self.window_end = now

    @property
    def elapsed(self) -> float:
        return self.window_end - self.window_start

    @contextmanager
    def __call__(self, section: str) -> Iterator[None]:
        if not self.measuring:
            yield
            return
        start = time.perf_counter()
        try:
            yield
        finally:
            self.current[section] += time.perf_counter() - start
