"""What each paper suite costs at paper scale on CPU, extrapolated from measured quick runs.

Each row's method is priced by the wall time of a measured quick-scale Hopper run (the committed
`results/quick/<method>/hopper/seed0/status.json`, or LWAIL's in `results/checks/icvf-20k/`:
its encoder's quality does not change what a step costs) times paper steps / quick steps; a method
with no quick run of its own is priced as the measured one it shares its loop with (PROXY).
Methods on ICVF also need one ICVF per task at its paper budget (200k-600k steps), priced from
the quick ICVF log. Other tasks are priced as Hopper (their env steps cost about the same
beside the updates).

Usage: python bench/estimate.py   (prints a Markdown table)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lwail.config import LWAILConfig, scaled  # noqa: E402
from lwail.experiments.suites import load_suite, suite_names  # noqa: E402
from lwail.tasks import get_task  # noqa: E402

QUICK = (ROOT / "results" / "quick", ROOT / "results" / "checks" / "icvf-20k")
PROXY = {
    "lwail-pwdice": "lwail",
    "lwail-curl": "lwail",
    "lwail-noemb": "lwail",
    "td3-sigmoid": "td3",
    "wdail-icvf": "wdail",
    "iqlearn-icvf": "iqlearn",
    "gail-icvf": "gail",
    "airl": "gail",
    "lwail-ppo": "wdail",
}
"""Unmeasured method -> the measured one with the same loop (PPO+critic, TD3, SAC, ...)."""
ON_ICVF = {"lwail", "lwail-ppo", "wdail-icvf", "iqlearn-icvf", "gail-icvf"}


def quick_hours(method: str) -> float:
    measured = PROXY.get(method, method)
    paths = (folder / measured / "hopper" / "seed0" / "status.json" for folder in QUICK)
    status = json.loads(next(path for path in paths if path.is_file()).read_text())
    return status["wall_time_s"] / 3600


def icvf_hours(task: str) -> float:
    """ICVF of `task` at its budget, at the stacked ensemble's measured rate on one core
    (`bench/icvf.py`'s bench/results/icvf.json)."""
    rate = json.loads((ROOT / "bench" / "results" / "icvf.json").read_text())
    return get_task(task).paper_icvf_steps / rate["stacked_steps_per_s"] / 3600


def main() -> int:
    factor = LWAILConfig().total_steps / scaled(LWAILConfig(), "quick").total_steps
    print("| suite | runs | CPU-hours (1 thread per run) | days on 2 cores |")
    print("| --- | --- | --- | --- |")
    for name in suite_names():
        suite = load_suite(name)
        if suite.scale != "paper":
            continue
        runs = len(suite.runnable) * len(suite.tasks) * len(suite.seeds)
        hours = sum(quick_hours(row.method) * factor for row in suite.runnable)
        hours *= len(suite.tasks) * len(suite.seeds)
        if any(row.method in ON_ICVF for row in suite.runnable):
            hours += sum(icvf_hours(task) for task in suite.tasks)
        print(f"| {name} | {runs} | {hours:.0f} | {hours / 48:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
