"""SUMMARY.md of the matmul-precision learning check (`bench/precision_check.sh`).

Usage: python bench/precision_summary.py results/checks/issue4-precision
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd


def main(root: Path) -> None:
    rows = []
    for status_file in sorted(root.glob("*/seed*/status.json")):
        run = status_file.parent
        curve = pd.read_csv(run / "curve.csv")
        config = json.loads((run / "config.json").read_text())["config"]
        rows.append(
            {
                "matmul_precision": config["matmul_precision"],
                "seed": config["seed"],
                "status": json.loads(status_file.read_text())["status"],
                "final": curve["normalized_score"].iloc[-1],
                "last 3": curve["normalized_score"].iloc[-3:].mean(),
            }
        )
    table = pd.DataFrame(rows)
    print("Normalized score at the last evaluation, and the mean of the last 3, per seed:\n")
    print(markdown(table))
    summary = table.groupby("matmul_precision", sort=False)[["final", "last 3"]].agg(
        lambda x: f"{x.mean():.1f} ± {x.std():.1f}"
    )
    print("\nMean ± standard deviation over the seeds:\n")
    print(markdown(summary.reset_index()))


def markdown(table: pd.DataFrame) -> str:
    """A Markdown table, floats to one decimal."""
    cells = [[f"{v:.1f}" if isinstance(v, float) else str(v) for v in row] for row in table.values]
    lines = ["| " + " | ".join(table.columns) + " |", "|" + " --- |" * len(table.columns)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in cells])


if __name__ == "__main__":
    main(Path(sys.argv[1]))
