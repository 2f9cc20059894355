"""The random datasets beside the paper's Table 2: size, episodes, and the D4RL-normalized
episode return, mean +- std over episodes. Reads the local `lwail/<task>/random-v0` datasets
(`lwail data random TASK`); writes bench/results/random-data-stats.md.

    python bench/random_data_stats.py [TASK ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from lwail.data.random import random_dataset_id
from lwail.data.store import load_episodes
from lwail.io import write_text
from lwail.tasks import get_task

PAPER_TABLE_2 = {
    "hopper": ("Hopper-random-v2", 999_996, "1.19 +- 1.16"),
    "halfcheetah": ("HalfCheetah-random-v2", 1_000_000, "0.07 +- 2.90"),
    "walker2d": ("Walker2d-random-v2", 999_997, "0.01 +- 0.09"),
    "ant-no-contacts": ("Ant-random-v2 (111-dim Ant-v2)", 999_930, "6.36 +- 10.07"),
}


def main(tasks: list[str]) -> None:
    lines = [
        "| task | ours: transitions, episodes | ours: normalized return | paper's dataset | "
        "its size | its normalized return |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name in tasks:
        task = get_task(name)
        episodes = load_episodes(random_dataset_id(task), task)
        scores = np.array([task.normalized_score(ep.episode_return) for ep in episodes])
        size = sum(len(ep) for ep in episodes)
        paper, paper_size, paper_score = PAPER_TABLE_2[name]
        lines.append(
            f"| {name} | {size}, {len(episodes)} | {scores.mean():.2f} +- {scores.std():.2f} | "
            f"{paper} | {paper_size} | {paper_score} |"
        )
    table = "\n".join(lines) + "\n"
    write_text(Path("bench/results/random-data-stats.md"), table)
    print(table, end="")


if __name__ == "__main__":
    main(sys.argv[1:] or list(PAPER_TABLE_2))
