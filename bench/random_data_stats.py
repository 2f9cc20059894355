"""The random datasets beside the paper's Table 2: size, episodes, and the D4RL-normalized
episode return, mean +- std over episodes. Reads the local `lwail/<task>/random-v0` datasets
(`lwail data random TASK`); writes bench/results/random-data-stats.md.

    python bench/random_data_stats.py [TASK ...]
"""

from __future__ import annotations

import sys

import numpy as np

from lwail.data.random import random_dataset_id
from lwail.data.store import load_episodes
from lwail.io import write_text
from lwail.report.appendix import MEASURED, RANDOM_DATA_STATS, paper_random_data
from lwail.report.frame import task_column
from lwail.tasks import get_task

TASKS = ("hopper", "halfcheetah", "walker2d", "ant-no-contacts")


def main(tasks: list[str]) -> None:
    paper = paper_random_data()  # the report's copy of Table 2, by the paper's task column
    lines = [
        f"| task | {' | '.join(MEASURED)} | paper's dataset | its size | its normalized return |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name in tasks:
        task = get_task(name)
        episodes = load_episodes(random_dataset_id(task), task)
        scores = np.array([task.normalized_score(ep.episode_return) for ep in episodes])
        size = sum(len(ep) for ep in episodes)
        theirs = paper.loc[task_column(name)]
        lines.append(
            f"| {name} | {size}, {len(episodes)} | {scores.mean():.2f} +- {scores.std():.2f} | "
            f"{theirs['dataset']} | {theirs['size']} | "
            f"{theirs['return_mean']:.2f} +- {theirs['return_std']:.2f} |"
        )
    table = "\n".join(lines) + "\n"
    write_text(RANDOM_DATA_STATS, table)
    print(table, end="")


if __name__ == "__main__":
    main(sys.argv[1:] or list(TASKS))
