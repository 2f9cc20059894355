"""What a run shows while it trains: a tqdm bar over its steps and one line per evaluation.

The line is the off-policy trainer's (`lwail.training.loop`): step, return, D4RL score, the mean
pseudo-reward when the method has one, the rate since the previous evaluation and the ETA.
Methods whose loop is someone else's (SB3's PPO, imitation's BC) report through `Progress`.
"""

from __future__ import annotations

import time
from weakref import WeakSet

from tqdm import tqdm


def eval_line(step: int, total: int, stats: dict[str, float], rate: float) -> str:
    """The line written after the evaluation at `step` of `total`, at `rate` steps/s."""
    eta = (total - step) / max(rate, 1e-9)
    pseudo = f" | pseudo {stats['pseudo_reward']:.3f}" if "pseudo_reward" in stats else ""
    return (
        f"step {step}/{total} | return {stats['return']:.1f} "
        f"| score {stats['normalized_score']:.1f}{pseudo} | {rate:.0f} steps/s "
        f"| ETA {duration(eta)}"
    )


def duration(seconds: float) -> str:
    """H:MM:SS, the hours unbounded (strftime of gmtime wraps them at 24 and fails past year
    9999)."""
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}"


class Progress:
    """A bar over `total` steps, `done` of them before this process (a resumed run);
    `evaluated` writes the line (none for the step-0 evaluation)."""

    def __init__(
        self, total: int, desc: str, enabled: bool, unit: str = "step", done: int = 0
    ) -> None:
        self.total, self.enabled = total, enabled
        self.bar = tqdm(
            total=total, initial=done, desc=desc, disable=not enabled, mininterval=2.0, unit=unit
        )
        self.last_time, self.last_step = time.time(), done
        OPEN.add(self)

    def advance_to(self, step: int) -> None:
        """Move the bar to `step` (steps done so far)."""
        if step > self.bar.n:
            self.bar.update(step - self.bar.n)

    def evaluated(self, step: int, stats: dict[str, float]) -> None:
        self.advance_to(step)
        now = time.time()
        if step > self.last_step and self.enabled:
            rate = (step - self.last_step) / max(now - self.last_time, 1e-9)
            self.bar.write(eval_line(step, self.total, stats, rate))
        self.last_time, self.last_step = now, step
        self.bar.set_postfix(score=f"{stats['normalized_score']:.1f}")

    def close(self) -> None:
        self.bar.close()
        OPEN.discard(self)


OPEN: WeakSet[Progress] = WeakSet()
"""The bars not closed yet: a run that fails leaves its bar open."""


def close_all() -> None:
    """Close the bars a failed run left open, so that the error after them starts a line."""
    for progress in list(OPEN):
        progress.close()
