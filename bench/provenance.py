"""The provenance the bundled weights carry (`lwail/bundled/experts/*.pt`, `.../encoders/*.pt`),
as Markdown.

Each file holds the metadata its maker wrote (`lwail expert train`, `lwail icvf train`); this
prints it, so that the READMEs quote the files rather than a hand-typed copy.
Usage: python bench/provenance.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent


def table(paths: list[Path], columns: list[str]) -> list[str]:
    lines = ["| file | " + " | ".join(columns) + " |", "|" + " --- |" * (len(columns) + 1)]
    for path in paths:
        meta = torch.load(path, map_location="cpu", weights_only=True)["metadata"]
        cells = [_cell(meta.get(column)) for column in columns]
        size = f"{path.stat().st_size / 1024:.0f} KB"
        lines.append(f"| `{path.relative_to(ROOT)}` ({size}) | " + " | ".join(cells) + " |")
    return lines


def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.1f}"
    return "" if value is None else str(value).replace("|", "\\|")


def main() -> int:
    experts = sorted((ROOT / "lwail/bundled/experts").glob("*.pt"))
    encoders = sorted(
        p
        for p in (ROOT / "lwail/bundled/encoders").glob("*.pt")
        if not p.name.endswith(".checkpoint.pt")
    )
    print("Experts:\n")
    columns = ["command", "steps", "best_step", "best_return", "best_normalized_score"]
    print("\n".join(table(experts, [*columns, "final_return", "wall_time_s"])))
    print("\nEncoders:\n")
    print("\n".join(table(encoders, ["dataset", "steps", "seed", "final_loss", "wall_time_s"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
