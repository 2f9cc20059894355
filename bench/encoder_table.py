"""The calibration table of lwail/bundled/encoders/README.md, from the checks in its
calibration/*.txt (`bash bench/encoder_calibration.sh`): it replaces the table between the README's
markers.

    python bench/encoder_table.py
"""

from __future__ import annotations

import re
from pathlib import Path

README = Path("lwail/bundled/encoders/README.md")
COLUMNS = (
    "cka_to_init",
    "step_over_raw",
    "velocity_share",
    "effective_rank",
    "saturated_over_expert",
)
KINDS = {"authors": "authors' released", "200k": "ours, 200k steps (bundled)",
         "20k": "ours, 20k steps", "40k": "ours, 40k steps",
         "init": "untrained (init, seed 0)"}  # fmt: skip
BEGIN, END = "<!-- calibration table: python bench/encoder_table.py -->", "<!-- end of table -->"


def row(path: Path) -> str:
    text = path.read_text()
    numbers = dict(re.findall(r"^  (\w+) +(-?[\d.]+)", text, flags=re.MULTILINE))
    task, kind = path.stem.rsplit("-", 1)
    verdict = "trained" if "verdict: a trained" in text else "untrained"
    cells = [numbers.get(key, "-") for key in COLUMNS]
    return f"| {task} | {KINDS[kind]} | {' | '.join(cells)} | {verdict} |"


def main() -> None:
    paths = sorted(Path("lwail/bundled/encoders/calibration").glob("*.txt"))
    lines = [
        f"| task | encoder | {' | '.join(COLUMNS)} | verdict |",
        "| --- | --- |" + " --- |" * (len(COLUMNS) + 1),
        *(row(path) for path in paths),
    ]
    table = "\n".join([BEGIN, *lines, END])
    readme = README.read_text()
    start, end = readme.index(BEGIN), readme.index(END) + len(END)
    README.write_text(readme[:start] + table + readme[end:])
    print(table)


if __name__ == "__main__":
    main()
