"""The tables of lwail/bundled/encoders/README.md: the calibration, from the checks in its
calibration/*.txt (`bash bench/encoder_calibration.sh`, `bash bench/bundled_checks.sh`), and each
bundled encoder's training, from its metadata (`log`: the loss) and its console log
(`logs/icvf-200k-TASK.log`: the check's numbers every 10k steps). Each replaces what lies
between its markers in the README.

    python bench/encoder_table.py
"""

from __future__ import annotations

import re
from pathlib import Path

import torch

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
TRAINING = "<!-- training table: python bench/encoder_table.py -->"
FOLDER = Path("lwail/bundled/encoders")
EVERY = 40_000
"""Steps between the training table's rows."""
LOG_LINE = re.compile(
    r"icvf step (\d+)/\d+ .*cka_to_init ([\d.]+) \| step_ratio ([\d.]+) \| raw_step_ratio ([\d.]+)"
)


def row(path: Path) -> str:
    text = path.read_text()
    numbers = dict(re.findall(r"^  (\w+) +(-?[\d.]+)", text, flags=re.MULTILINE))
    task, kind = path.stem.rsplit("-", 1)
    verdict = "trained" if "verdict: a trained" in text else "untrained"
    cells = [numbers.get(key, "-") for key in COLUMNS]
    return f"| {task} | {KINDS[kind]} | {' | '.join(cells)} | {verdict} |"


def training_rows(encoder: Path) -> list[str]:
    """Every EVERY steps of a bundled encoder's training: its loss (the mean of the metadata's
    1000-step rows since the last row) and the check's numbers its console log gave there."""
    metadata = torch.load(encoder, map_location="cpu", weights_only=True)["metadata"]
    task = encoder.name.removesuffix("-icvf.pt")
    console = (FOLDER / "logs" / f"icvf-200k-{task}.log").read_text(errors="replace")
    checks = {int(m[0]): m[1:] for m in LOG_LINE.findall(console)}
    rows, losses = [], []
    for entry in metadata["log"]:
        losses.append(entry["icvf/loss"])
        if entry["step"] % EVERY:
            continue
        cka, step, raw = checks.get(entry["step"], ("-", "-", "-"))
        over_raw = f"{float(step) / float(raw):.3f}" if raw != "-" else "-"
        rows.append(
            f"| {task} | {entry['step']} | {sum(losses) / len(losses):.3f} | {cka} | {over_raw} |"
        )
        losses = []
    hours = metadata.get("wall_time_s", 0) / 3600
    return [*rows, f"| {task} | wall time | {hours:.1f} h | | |"]


def replace(readme: str, begin: str, lines: list[str]) -> str:
    start = readme.index(begin)
    end = readme.index(END, start) + len(END)
    return readme[:start] + "\n".join([begin, *lines, END]) + readme[end:]


def main() -> None:
    paths = sorted((FOLDER / "calibration").glob("*.txt"))
    calibration = [
        f"| task | encoder | {' | '.join(COLUMNS)} | verdict |",
        "| --- | --- |" + " --- |" * (len(COLUMNS) + 1),
        *(row(path) for path in paths),
    ]
    bundled = [
        path
        for path in sorted(FOLDER.glob("*-icvf.pt"))
        if torch.load(path, map_location="cpu", weights_only=True)["metadata"].get("steps")
        == 200_000
    ]
    training = [
        "| task | step | ICVF loss (mean since the row above) | cka_to_init | step_over_raw |",
        "| --- | --- | --- | --- | --- |",
        *(line for path in bundled for line in training_rows(path)),
    ]
    readme = replace(README.read_text(), BEGIN, calibration)
    README.write_text(replace(readme, TRAINING, training))
    print("\n".join(calibration + training))


if __name__ == "__main__":
    main()
