"""The scores as CSV beside the report, for other tools (pandas, rliable, a spreadsheet)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from lwail.io import write_text
from lwail.report.frame import FINAL_EVALS, METRICS, counted

RUN = ["run", "suite", "row", "method", "setting", "task", "column", "seed", "scale", "budget"]
DATA_FILES = {
    "scores.csv": f"one row per counted run and evaluation: {', '.join(RUN)}, step, "
    + ", ".join(METRICS),
    "final_scores.csv": f"one row per counted run: its identity, `final` (the mean normalized "
    f"score of its last {FINAL_EVALS} evaluations), `final_step`, `evaluations`, the "
    "correlations of Figures 8-9 after the first critic update (Pearson `r_pseudo_reward`, "
    "`r_pseudo_reward_raw`; Spearman `rho_pseudo_reward`, `rho_pseudo_reward_raw`), the expert "
    "data's "
    "own score, commit, host, device and wall time",
    "cells.csv": "one row per paper cell at each budget our runs had: table, row, column, "
    "scale, budget, n (seeds), mean, std, seeds, the paper's mean and std, and whether the "
    "budgets agree",
}
FINAL_COLUMNS = [
    *RUN,
    "evaluations",
    "final_step",
    "final",
    "r_pseudo_reward",
    "r_pseudo_reward_raw",
    "rho_pseudo_reward",
    "rho_pseudo_reward_raw",
    "expert_dataset_id",
    "expert_score",
    "commit",
    "host",
    "device",
    "wall_s",
    "reused_from",
]
CELL_COLUMNS = [
    "table",
    "row",
    "column",
    "scale",
    "budget",
    "n",
    "mean",
    "std",
    "seeds",
    "paper_mean",
    "paper_std",
    "comparable",
]


def write_data(
    frame: pd.DataFrame, scores: pd.DataFrame, cells: list[pd.DataFrame], out: Path
) -> list[Path]:
    """out/scores.csv, out/final_scores.csv and out/cells.csv (DATA_FILES); the paths."""
    settings = scores.set_index("run")["setting"]
    evaluations = counted(frame).assign(setting=lambda f: f["run"].map(settings))
    tables = {
        "scores.csv": evaluations[[*RUN, "step", *METRICS]],
        "final_scores.csv": scores[FINAL_COLUMNS],
        "cells.csv": pd.concat(cells) if cells else pd.DataFrame(columns=CELL_COLUMNS),
    }
    paths = []
    for name, table in tables.items():
        write_text(out / name, table.to_csv(index=False))
        paths.append(out / name)
    return paths
