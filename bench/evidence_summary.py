"""The per-task tables of results/quick/README.md from the evidence grid's committed runs.

For each task: every method's final score (the mean of its last 3 evaluations, the project's
one definition), its best evaluation, its wall time, for LWAIL's critic its estimate at its
first and last update (how far the agent is from the expert), and the expert's own normalized score
(the ceiling: the trajectory the runs imitate, as `config.json` records it, else the best of
the first 10 episodes in the expert data's committed log).

Usage: python bench/evidence_summary.py [ROOT ...]   (default: the evidence grid, Table 10's
quick runs and the maze2d LWAIL run, each a folder of ROW/TASK/seed0 run folders)
"""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("hopper", "halfcheetah", "walker2d", "ant-no-contacts", "ant", "maze2d-medium-dense")
QUICK = ROOT / "results" / "quick"
ROOTS = (QUICK / "evidence" / "quick", QUICK / "table10" / "quick", QUICK / "maze2d")
LOGS = (QUICK / "evidence" / "logs",)


def read_curve(run: Path) -> list[dict[str, float]]:
    with open(run / "curve.csv") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def scores(curve: list[dict[str, float]]) -> tuple[float, float, int]:
    """(mean of the last 3 evaluations, best evaluation, its step)."""
    best = max(curve, key=lambda row: row["normalized_score"])
    final = sum(row["normalized_score"] for row in curve[-3:]) / min(3, len(curve))
    return final, best["normalized_score"], int(best["step"])


def final_and_best(run: Path) -> tuple[float, float, int, float]:
    """(mean of the last 3 evaluations, best evaluation, its step, wall time in minutes)."""
    curve = read_curve(run)
    return (*scores(curve), curve[-1]["wall_time_s"] / 60)


def critic_gap(run: Path) -> str:
    """The critic's estimate, mean tanh f(expert) - mean tanh f(agent), at its first and last
    update: -2 is an agent the critic tells from the expert on every pair, 0 one it cannot.
    Blank for methods without LWAIL's critic."""
    if not json.loads((run / "config.json").read_text())["method"].startswith("lwail"):
        return ""  # WDAIL's critic logs the same key with the opposite sign and another scale
    with open(run / "train.csv") as f:
        rows = [r for r in csv.DictReader(f) if r.get("critic/wasserstein")]
    if not rows:
        return ""
    first, last = (float(r["critic/wasserstein"]) for r in (rows[0], rows[-1]))
    return f"{first:.2f} -> {last:.2f}"


def ceiling(task: str, runs: list[Path]) -> str:
    for run in runs:
        score = json.loads((run / "config.json").read_text())["config"].get("expert_score")
        if score is not None:
            return f"{score:.1f}"
    for logs in LOGS:
        log = logs / f"data-expert-{task}.log"
        if log.is_file():
            scores = re.findall(r"episode (\d+): return \S+ \(normalized (\S+)\)", log.read_text())
            return f"{max(float(s) for i, s in scores if int(i) < 10):.1f} (log)"
    return "?"


def complete_runs(root: Path, task: str) -> dict[str, Path]:
    """Row name -> the complete seed-0 run of `task` under `root` (`root/ROW/TASK/seed0`)."""
    return {
        s.parent.parent.parent.name: s.parent
        for s in sorted(root.glob(f"*/{task}/seed0/status.json"))
        if json.loads(s.read_text()).get("status") == "complete"
    }


def main(roots: list[Path]) -> None:
    for task in TASKS:
        # Rows the grid has not run on a task yet are taken from the learning checks of
        # results/quick/METHOD/TASK (Hopper's LWAIL and TD3), marked as such.
        grid = {row: run for root in roots for row, run in complete_runs(root, task).items()}
        checks = complete_runs(QUICK, task)
        found = grid | {
            f"{row} (learning check)": run for row, run in checks.items() if row not in grid
        }
        runs = [found[row] for row in sorted(found)]
        if not runs:
            continue
        print(f"\n### {task} (expert: {ceiling(task, runs)})\n")
        print("| row | final (mean of last 3) | best (step) | wall | critic, first -> last |")
        print("| --- | --- | --- | --- | --- |")
        for row, run in sorted(found.items()):
            final, best, step, wall = final_and_best(run)
            gap = critic_gap(run)
            print(f"| {row} | {final:.1f} | {best:.1f} ({step}) | {wall:.0f} min | {gap} |")


if __name__ == "__main__":
    main([Path(arg) for arg in sys.argv[1:]] or list(ROOTS))
