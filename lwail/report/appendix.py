"""The paper's Tables 2 and 3 beside ours: the random data ICVF trains on, and LWAIL's
hyperparameters.

- Table 2 (`paper/random-data.csv`, the appendix's numbers): each D4RL random dataset's size
  and normalized return. Ours are what `python bench/random_data_stats.py` measured on the
  project's own random data (`lwail data random TASK`), as it wrote them to RANDOM_DATA_STATS,
  read where the report is made: the report loads no dataset (a clone has downloaded none).
  Beside them, the random datasets the runs' encoders record having trained on
  (`encoder_dataset`).
- Table 3 (`paper/hyperparameters.csv`): each hyperparameter with the config key that sets it
  here (`key`), the paper's value in that key's terms (`as_config`, JSON) and how the key
  stands for it where that needs saying (`ours_note`). Ours are the
  values the counted LWAIL runs ran with: their config.json's, or for a key an older run does
  not record, the typed config's default at its scale (`lwail.config`). The activation and the
  optimizer are no setting here: FIXED_IN_CODE says what the code uses.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import pandas as pd

from lwail.paths import package_file
from lwail.report.cells import MISSING, lookup
from lwail.report.frame import task_column
from lwail.report.tables import DASH, Grid, steps_text

RANDOM_DATA_STATS = Path("bench", "results", "random-data-stats.md")
"""What `python bench/random_data_stats.py` writes, relative to the project's folder."""
MEASURED = ("ours: transitions, episodes", "ours: normalized return")
"""The columns of RANDOM_DATA_STATS that hold our numbers."""
FIXED_IN_CODE = {
    "Activation Function": "ReLU (lwail.rl.nets.mlp)",
    "Optimizer": "Adam (torch.optim.Adam)",
}
"""What our code uses where the paper's Table 3 names no setting of ours."""
LWAIL = "lwail"


def paper_random_data() -> pd.DataFrame:
    """Table 2, one row per task column (hopper, halfcheetah, walker2d, ant): dataset, size,
    return_mean, return_std."""
    path = package_file("report", "paper", "random-data.csv")
    return pd.read_csv(path).set_index("column")


def paper_hyperparameters() -> pd.DataFrame:
    """Table 3, in the paper's order: type, hyperparameter, value, note, key, as_config,
    ours_note."""
    path = package_file("report", "paper", "hyperparameters.csv")
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def measured_random_data(path: Path = RANDOM_DATA_STATS) -> dict[str, tuple[str, str]]:
    """Per task, our (transitions and episodes, normalized return mean ± std) as
    `bench/random_data_stats.py` wrote them to `path`; {} where it has not run."""
    if not path.is_file():
        return {}
    rows = [
        [cell.strip() for cell in line.strip().strip("|").split("|")]
        for line in path.read_text().splitlines()
        if line.startswith("|")
    ]
    header, body = rows[0], rows[2:]
    at = [header.index(name) for name in ("task", *MEASURED)]
    return {row[at[0]]: (row[at[1]], row[at[2]].replace("+-", "±")) for row in body}


def random_data_grid(scores: pd.DataFrame, path: Path = RANDOM_DATA_STATS) -> Grid:
    """Per task column of Table 2: the random datasets our runs' encoders trained on (with
    their runs), our measured size and return where measured, and the paper's."""
    paper = paper_random_data()
    measured = measured_random_data(path)
    trained = scores.dropna(subset=["encoder_dataset"])
    rows = []
    for column, theirs in paper.iterrows():
        tasks = sorted({t for t in measured if task_column(t) == column})
        tasks += sorted({t for t in trained["task"] if task_column(t) == column} - set(tasks))
        for task in tasks or [DASH]:
            mine = trained[trained["task"] == task]["encoder_dataset"]
            used = ", ".join(f"{d} ({runs(n)})" for d, n in sorted(Counter(mine).items()))
            size, score = measured.get(task, ("not measured", "not measured"))
            their_return = f"{theirs['return_mean']:.2f} ± {theirs['return_std']:.2f}"
            line = [column, task, used or "no run records it", size, score]
            line += [str(theirs["dataset"]), f"{int(theirs['size'])}", their_return]
            rows.append([[x] for x in line])
    header = ["column", "our task", "its random data, as runs record it", *MEASURED]
    return Grid([*header, "paper's dataset", "its size", "its normalized return"], rows)


@dataclass(frozen=True)
class Hyperparameter:
    """One line of Table 3 beside the values our LWAIL runs ran with."""

    type: str
    name: str
    paper: str
    key: str
    """Our config key that sets it; '' where it is no setting here."""
    note: str
    """How the key stands for it, where that needs saying."""
    ours: str
    same: bool | None
    """Whether every run's value is the paper's; None where it is no setting here."""


@cache
def _typed_defaults(method: str, scale: str) -> dict[str, Any]:
    """The method's typed config at `scale` as config.json would record it."""
    from lwail.config import to_dict
    from lwail.experiments.registry import all_methods

    config = to_dict(all_methods()[method].config(scale))
    return json.loads(json.dumps(config, default=str))


def _value(run: Any, key: str) -> Any:
    """A run's value at `key`: recorded, else its method's typed default at its scale."""
    found = lookup(json.loads(run.config), key)
    if found is MISSING:
        found = lookup(_typed_defaults(run.method, run.scale), key)
    return found


def _shown(key: str, value: Any) -> str:
    """200000 -> '200k steps' for the budget; 0.0003 -> '0.0003'; [256, 256] as it is."""
    if key == "total_steps" and isinstance(value, int):
        return f"{steps_text(value)} steps"
    if isinstance(value, float):
        return f"{value:g}"
    return json.dumps(value, separators=(", ", ": "))


def hyperparameters(scores: pd.DataFrame) -> list[Hyperparameter]:
    """Table 3's lines with the values of the counted LWAIL runs (`scores`: one per run)."""
    lwail = list(scores[scores["method"] == LWAIL].itertuples())
    found = []
    for line in paper_hyperparameters().itertuples():
        paper = line.value + (f" ({line.note})" if line.note else "")
        if not line.key:
            found.append(Hyperparameter(line.type, line.hyperparameter, paper, "", "", "", None))
            continue
        values = Counter(json.dumps(_value(run, line.key)) for run in lwail)
        ours = ", ".join(
            f"{_shown(line.key, json.loads(v))} ({runs(n)})" for v, n in sorted(values.items())
        )
        same = bool(values) and all(json.loads(v) == json.loads(line.as_config) for v in values)
        named = (line.type, line.hyperparameter, paper, line.key, line.ours_note)
        found.append(Hyperparameter(*named, ours, same))
    return found


def hyperparameter_grid(scores: pd.DataFrame) -> Grid:
    """Table 3 beside our LWAIL runs' values, and whether they are the paper's."""
    rows = []
    for h in hyperparameters(scores):
        if h.same is None:
            ours, agree = FIXED_IN_CODE.get(h.name, "not a setting here"), "in code"
        else:
            note = f": {h.note}" if h.note else ""
            ours = f"{h.ours or 'no LWAIL run'} (`{h.key}`{note})"
            agree = "same" if h.same else "differs"
        rows.append([[h.type], [h.name], [h.paper], [ours], [agree]])
    return Grid(
        ["type", "hyperparameter", "paper", "ours: LWAIL runs (config key)", "vs the paper"], rows
    )


STATED_ELSEWHERE = ("total_steps",)
"""Keys page 1 states a line of its own for (the env steps): not repeated as a hyperparameter."""


def hyperparameter_departures(scores: pd.DataFrame) -> str | None:
    """Table 3's settings where our LWAIL runs differ from the paper's, in a line, but those
    STATED_ELSEWHERE; None if none do."""
    lines = hyperparameters(scores)
    differ = {h.key: h for h in lines if h.same is False and h.key not in STATED_ELSEWHERE}
    if not differ:
        return None
    parts = [f"`{h.key}` ({h.name.lower()}) {h.ours}, not {h.paper}" for h in differ.values()]
    return f"Hyperparameters (Table 3) of the LWAIL runs: {'; '.join(parts)}."


def runs(count: int) -> str:
    """'1 run', '12 runs'."""
    return f"{count} run{'s' if count != 1 else ''}"
