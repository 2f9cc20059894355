"""Which of the paper's cells a run fills: decided from its recorded config, not its labels.

The paper's tables and figures are the suite files that define them (PAPER_GRIDS:
lwail/suites/table4.toml ... table10.toml, figure8.toml, figure9.toml). A row of one is a method and
config options, a column a task. A run fills the cell (suite, row, task) when

- its method trains as the row's (the same learner: `lwail --encoder none` is Table 5's
  `lwail-noemb`, which is LWAIL with that default), and its task is the column's, and
- its config agrees with the row on every setting key (`setting_keys`): the option keys any
  suite file sets, since they are what tells rows apart (num_trajectories, subsample,
  expert_dataset, critic.input_form, ...), and `encoder` (any saved ICVF file counts as ICVF,
  as `auto` does). A key the row does not set means the method's default at the run's scale;
  a key an older run does not record means it ran with that default.

whichever suite or command made it: the default LWAIL Hopper run fills row 1 of Tables 4-8 and
Figures 8-9. The other config fields are not compared (the budgets differ by scale by design),
so a run made with `--set` on a field no suite sets fills the cells of its method's defaults.
A cell takes one run per seed at a budget: a runner's copy of a run (`reused_from`) yields to
the run itself, then the first folder.
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any

import pandas as pd

from lwail.report.paper import paper_tables

FIGURES = ("figure8", "figure9")
MISSING = object()
"""A key a recorded config does not hold."""
EMBEDDINGS = ("none", "pwdice", "curl")
"""`encoder` values that are not ICVF; 'auto' and a file path are both an ICVF phi."""


@cache
def paper_grids() -> dict[str, Any]:
    """The suite (lwail.experiments.suites.Suite) of every paper table and figure, by name."""
    from lwail.experiments.suites import load_suite

    return {name: load_suite(name) for name in [*paper_tables(), *FIGURES]}


@cache
def setting_keys() -> tuple[str, ...]:
    """`encoder` and every option key that any suite file's rows set, as dotted keys."""
    from lwail.experiments.suites import load_suite, suite_names

    keys = {"encoder"}
    for name in suite_names():
        keys |= {key for row in load_suite(name).rows for key in _dotted(row.options)}
    return tuple(sorted(keys))


def _dotted(options: dict[str, Any], prefix: str = "") -> list[str]:
    """A suite row's option keys, nested tables as dotted keys (`critic.input_form`)."""
    keys = []
    for key, value in options.items():
        if isinstance(value, dict):
            keys += _dotted(value, f"{prefix}{key}.")
        else:
            keys.append(f"{prefix}{key}")
    return keys


def lookup(config: dict[str, Any], key: str) -> Any:
    """The value at a dotted key of a config as config.json records it, else MISSING."""
    value: Any = config
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            return MISSING
        value = value[part]
    return value


def _as_json(key: str, value: Any) -> Any:
    """`value` as config.json would read back (tuples as lists), an encoder as its kind."""
    if key == "encoder" and value not in EMBEDDINGS:
        return "icvf"
    return json.loads(json.dumps(value, default=str))


def learner(method: str) -> tuple[Any, ...] | None:
    """What a method trains: its train function, config class, reward and the defaults it sets
    on keys that are not setting keys (None if not registered). Methods that differ only in a
    setting key's default (lwail and lwail-noemb: `encoder`) share it."""
    from lwail.experiments.registry import all_methods

    registered = all_methods().get(method)
    if registered is None:
        return None
    own = tuple(sorted((k, repr(v)) for k, v in registered.overrides.items()))
    others = tuple((k, v) for k, v in own if k not in setting_keys())
    return registered.train, registered.config_class, registered.reward, others


@cache
def defaults(
    method: str, scale: str, options: tuple[tuple[str, Any], ...] = ()
) -> dict[str, Any] | None:
    """The method's values at the setting keys its config has, at `scale` (the paper's for a
    scale it does not know) with `options` (typed dotted overrides) applied; None for a method
    that is not registered."""
    from lwail.config import SCALES, to_dict
    from lwail.experiments.registry import all_methods

    registered = all_methods().get(method)
    if registered is None:
        return None
    config = to_dict(registered.config(scale if scale in SCALES else "paper", **dict(options)))
    found = {key: lookup(config, key) for key in setting_keys()}
    return {key: _as_json(key, value) for key, value in found.items() if value is not MISSING}


def run_setting(method: str, scale: str, config: dict[str, Any]) -> dict[str, Any] | None:
    """A run's values at the setting keys its method has (its method's default where its
    config.json does not record one); None for a method that is not registered."""
    default = defaults(method, scale)
    if default is None:
        return None
    recorded = {key: lookup(config, key) for key in default}
    return {
        key: default[key] if value is MISSING else _as_json(key, value)
        for key, value in recorded.items()
    }


@cache
def any_grid(name: str) -> Any:
    """A paper grid, or any other suite file by name (the runs' own grids)."""
    from lwail.experiments.suites import load_suite

    return paper_grids().get(name) or load_suite(name)


@cache
def row_setting(suite: str, label: str, scale: str) -> dict[str, Any] | None:
    """The setting keys' values a suite row asks for at `scale`."""
    from lwail.experiments.registry import all_methods
    from lwail.parsing import typed_overrides

    row = any_grid(suite).row(label)
    method = all_methods().get(row.method)
    if method is None:
        return None
    where = f"{suite}.toml: row {label!r}: options"
    options = typed_overrides(row.options, method.config("paper"), where)
    return defaults(row.method, scale, tuple(sorted(options.items())))


def setting_label(method: str, scale: str, config: dict[str, Any]) -> str:
    """The method and the setting keys where the run departs from the method's defaults:
    'lwail', 'lwail (critic.input_form=difference)'."""
    setting, default = run_setting(method, scale, config), defaults(method, scale)
    if setting is None or default is None:
        return method
    changed = [f"{key}={setting[key]}" for key in setting if setting[key] != default[key]]
    return f"{method} ({', '.join(changed)})" if changed else method


def with_settings(scores: pd.DataFrame) -> pd.DataFrame:
    """`scores` (one row per run) with its `setting` label."""
    labels = [setting_label(r.method, r.scale, json.loads(r.config)) for r in scores.itertuples()]
    return scores.assign(setting=labels)


def cell_matches(scores: pd.DataFrame, grids: tuple[str, ...] | None = None) -> pd.DataFrame:
    """One row per (run, cell it matches): the run's score columns with `suite` and `row` set
    to the cell's (a paper table or figure, or the suite files named in `grids`, and its row
    label)."""
    found = []
    names = tuple(paper_grids()) if grids is None else grids
    for index, run in scores.iterrows():
        setting = run_setting(run["method"], run["scale"], json.loads(run["config"]))
        if setting is None:  # a method this code does not know fills no cell
            continue
        trains = learner(run["method"])
        for name in names:
            grid = any_grid(name)
            if run["task"] not in grid.tasks:
                continue
            for row in grid.runnable:
                same = learner(row.method) == trains
                if same and row_setting(name, row.label, run["scale"]) == setting:
                    found.append((index, name, row.label))
    if not found:
        return scores.iloc[:0].assign(suite=[], row=[])
    index, suites, rows = zip(*found, strict=True)
    return scores.loc[list(index)].assign(suite=list(suites), row=list(rows))


def one_per_seed(matches: pd.DataFrame) -> pd.DataFrame:
    """The runs that fill the cells: one per seed per cell and budget, a runner's copy of a
    run after the run itself, then the first folder."""
    ordered = matches.assign(copy=matches["reused_from"].notna()).sort_values(["copy", "run"])
    cell = ["suite", "row", "column", "scale", "budget", "seed"]
    return ordered.drop_duplicates(cell).drop(columns="copy").reset_index(drop=True)
