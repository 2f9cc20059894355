"""How long the CLI's quick answers take: `lwail --help`, `--version`, `methods`, `envs`, each
the median wall time of 5 fresh processes, beside `python -c pass` (the interpreter's own start)
in the same run. Run it on an otherwise idle machine: a busy core is what it would measure.

    python bench/cli_latency.py   (writes bench/results/cli-latency.json)
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from lwail.io import write_json

ROOT = Path(__file__).resolve().parent.parent
LWAIL = Path(sys.executable).with_name("lwail")
COMMANDS = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "lwail --help": [str(LWAIL), "--help"],
    "lwail --version": [str(LWAIL), "--version"],
    "lwail methods": [str(LWAIL), "methods"],
    "lwail envs": [str(LWAIL), "envs"],
}
ROUNDS = 5


def wall_time(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    record = {
        name: round(statistics.median(wall_time(command) for _ in range(ROUNDS)), 3)
        for name, command in COMMANDS.items()
    }
    record["load_average_1min"] = round(os.getloadavg()[0], 2)
    out = ROOT / "bench" / "results" / "cli-latency.json"
    write_json(out, record)
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
