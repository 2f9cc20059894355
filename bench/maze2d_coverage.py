"""How much of each maze the task-agnostic random data covers: episodes of uniform random
actions from the fixed start (the earlier recipe) beside episodes that start in a
uniformly random free cell (`Task.random_starts`, what `lwail data random` does now).

Usage: python bench/maze2d_coverage.py [--steps N]   (default 200k steps per maze and recipe)
Writes results/checks/maze2d-coverage.md (the fraction of free cells visited) and
results/checks/maze2d-coverage.png (log visit counts per cell).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lwail.data.random import collect_random  # noqa: E402
from lwail.envs.maze2d import free_cells, layout  # noqa: E402
from lwail.tasks import get_task  # noqa: E402

MAZES = {"maze2d-medium": "Medium", "maze2d-large": "Large"}
OUT = ROOT / "results" / "checks"


def visits(task_name: str, steps: int, random_starts: bool) -> np.ndarray:
    """Visit counts per maze cell of `steps` random-action transitions."""
    task = get_task(task_name)
    if not random_starts:
        task = dataclasses.replace(task, random_starts=None)
    maze = layout(MAZES[task_name])
    counts = np.zeros((len(maze.grid), len(maze.grid[0])))
    for episode in collect_random(task, steps, seed=0):
        for x, y in episode.observations[:, :2]:
            row, col = maze.xy_to_cell(np.array([x, y]))
            counts[row, col] += 1
    return counts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    args = parser.parse_args()
    figure, axes = plt.subplots(2, len(MAZES), figsize=(5 * len(MAZES), 8))
    lines = [
        "# Maze2d random data: coverage",
        "",
        f"`python bench/maze2d_coverage.py --steps {args.steps}`: {args.steps} uniform-random-"
        "action transitions per maze and recipe (seed 0). A cell counts as covered when at "
        "least one observation falls in it.",
        "",
        "| maze | free cells | covered, fixed start | covered, random free-cell starts |",
        "| --- | --- | --- | --- |",
    ]
    for column, task_name in enumerate(MAZES):
        maze = layout(MAZES[task_name])
        free = free_cells(maze)
        covered = []
        for row, random_starts in enumerate((False, True)):
            counts = visits(task_name, args.steps, random_starts)
            covered.append(sum(counts[cell] > 0 for cell in free))
            walls = np.array(maze.grid, dtype=bool)
            shown = np.ma.masked_where(walls, np.log10(counts + 1))
            image = axes[row, column].imshow(shown, cmap="viridis")
            axes[row, column].set_title(
                f"{task_name}, {'random free-cell starts' if random_starts else 'fixed start'}: "
                f"{covered[-1]}/{len(free)} cells"
            )
            figure.colorbar(image, ax=axes[row, column], label="log10(visits + 1)")
        lines.append(f"| {task_name} | {len(free)} | {covered[0]} | {covered[1]} |")
    figure.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    figure.savefig(OUT / "maze2d-coverage.png", dpi=100)
    (OUT / "maze2d-coverage.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
