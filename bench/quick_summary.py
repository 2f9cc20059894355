"""The table of results/quick/README.md, from the committed run folders (seed 0 unnamed).

Usage: python bench/quick_summary.py [results/quick]
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def main(root: Path) -> None:
    header = ["method", "status", "last evaluation (step)", "mean of last 3", "best (step)", "wall"]
    print("| " + " | ".join(header) + " |")
    print("| --- | --- | --- | --- | --- | --- |")
    for status_file in sorted(root.glob("*/hopper/seed*/status.json")):
        run = status_file.parent
        seed = "" if run.name == "seed0" else f", {run.name}"
        status = json.loads(status_file.read_text())
        with open(run / "curve.csv") as f:
            curve = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        best = max(curve, key=lambda row: row["normalized_score"])
        last = sum(row["normalized_score"] for row in curve[-3:]) / min(3, len(curve))
        print(
            f"| {run.parent.parent.name}{seed} | {status['status']} "
            f"| {curve[-1]['normalized_score']:.1f} ({int(curve[-1]['step'])}) | {last:.1f} "
            f"| {best['normalized_score']:.1f} ({int(best['step'])}) "
            f"| {curve[-1]['wall_time_s'] / 60:.0f} min |"
        )


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/quick"))
