"""The paper's numbers as data: `report/paper/tableN.csv`, transcribed from the appendix.

Each file has a `row` column (the paper's row labels, exactly), one column per task
(hopper, halfcheetah, walker2d, ant; maze2d in Table 10) holding the mean, `<task>_std` where the
paper gives ± std, and `average` where the paper has an Average column.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from lwail.paths import package_file

PAPER_DIR = package_file("report", "paper")
AVERAGE = "average"
STD_SUFFIX = "_std"
TITLES = {
    "table4": "Table 4: multiple expert trajectories",
    "table5": "Table 5: embedding methods",
    "table6": "Table 6: subsampled expert trajectories",
    "table7": "Table 7: downstream RL algorithm",
    "table8": "Table 8: ICVF with other methods",
    "table9": "Table 9: HalfCheetah with mismatched dynamics",
    "table10": "Table 10: TD3 with and without a sigmoid on the true reward",
}


@dataclass(frozen=True)
class PaperTable:
    """One of the paper's tables: its rows, task columns and values."""

    name: str
    title: str
    rows: tuple[str, ...]
    columns: tuple[str, ...]
    """The task columns, in the paper's order (not the average)."""
    has_average: bool
    values: pd.DataFrame
    """Long form: row, column (a task or AVERAGE), paper_mean, paper_std (NaN if not given)."""


def _std(wide: pd.DataFrame, row: str, column: str) -> float:
    name = column + STD_SUFFIX
    return float(wide.at[row, name]) if name in wide.columns else float("nan")


def read_paper_table(path: Path) -> PaperTable:
    """Parse one `tableN.csv`."""
    wide = pd.read_csv(path, dtype={"row": str}).set_index("row")
    means = [c for c in wide.columns if not c.endswith(STD_SUFFIX)]
    values = pd.DataFrame(
        [
            {
                "row": row,
                "column": column,
                "paper_mean": float(wide.at[row, column]),
                "paper_std": _std(wide, row, column),
            }
            for row in wide.index
            for column in means
        ]
    )
    return PaperTable(
        name=path.stem,
        title=TITLES.get(path.stem, path.stem),
        rows=tuple(wide.index),
        columns=tuple(c for c in means if c != AVERAGE),
        has_average=AVERAGE in means,
        values=values,
    )


def paper_tables(directory: Path = PAPER_DIR) -> dict[str, PaperTable]:
    """Every `table*.csv` in `directory`, by name (table4 ... table10), in table order."""
    paths = sorted(directory.glob("table*.csv"), key=lambda p: (len(p.stem), p.stem))
    return {path.stem: read_paper_table(path) for path in paths}
