"""What a config class declares about its fields beside their defaults: the range of each
numeric field (`FIELD_BOUNDS`) and the budgets each scale gives them (`SCALE_BUDGETS`).

Every config class, the nested ones (`lwail.rl`'s) included, declares its own fields' entries as
class-level tables; `lwail.config` reads them from the config it is given, along the class's
bases. This module sits below both so that `lwail.rl` can declare its tables without importing
`lwail.config`, which imports `lwail.rl`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from lwail.parsing import MAX_BUDGET


@dataclass(frozen=True)
class Bound:
    """The values a numeric config field may take: finite numbers from `low` to `high`, each
    end included unless `open_low` / `open_high` says otherwise."""

    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False

    def admits(self, value: float) -> bool:
        if isinstance(value, float) and not math.isfinite(value):
            return False
        above = value > self.low if self.open_low else value >= self.low
        below = value < self.high if self.open_high else value <= self.high
        return above and below

    def describe(self, integer: bool) -> str:
        """E.g. 'a positive integer', 'a number in (0, 1]', for the error message."""
        kind = "an integer" if integer else "a number"
        if self.high < math.inf:
            low, high = "(["[not self.open_low], ")]"[not self.open_high]
            return f"{kind} in {low}{_number(self.low)}, {_number(self.high)}{high}"
        if self.low == -math.inf:
            return "a finite number"
        if self.low == 0 and self.open_low:
            return "a positive integer" if integer else "a finite number > 0"
        return f"{kind} {'>' if self.open_low else '>='} {_number(self.low)}"


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


FieldBounds = dict[str, Bound]
"""A class's `FIELD_BOUNDS`: field name -> its range (a tuple field's holds for each entry)."""
ScaleBudgets = dict[str, dict[str, Any]]
"""A class's `SCALE_BUDGETS`: scale -> {field (dotted into a nested config) -> value}."""

FINITE = Bound()
POSITIVE = Bound(0, open_low=True)
NON_NEGATIVE = Bound(0)
DISCOUNT = Bound(0, 1, open_low=True)
PROBABILITY = Bound(0, 1)
BUDGET = Bound(1, MAX_BUDGET)
"""Steps and sizes: a buffer past the largest budget is never filled, so a mistyped size is
refused, not capped."""
