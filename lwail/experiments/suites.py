"""The paper's grids as data: one TOML file per table and figure under `lwail/suites/`, read and
checked here, and turned into trials (one run of one method on one task with one seed).

A suite file (schema in lwail/suites/README.md) names the paper's columns (`tasks`) and rows; a
row is a registered method with config `options`, or `paper_only` (a row the paper quotes from
another paper, which nothing here runs). The paper's numbers are the report's
(lwail/report/paper/*.csv). Every key is checked when the file is read; method names and option
values are checked against the method registry when a grid is planned (`plan`), since some methods
land after their suite. A trial's run folder is

    <storage>/<suite>/<scale>/<row-slug>/<task>/seed<N>/

so a quick and a paper run never share a folder, and its trial id is that path below <storage>.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lwail.errors import UserError
from lwail.parsing import parse_seeds, typed_overrides
from lwail.paths import package_file

SUITES_DIR = package_file("suites")
DEFAULT_STORAGE = Path("results")

SUITE_KEYS = {
    "name": "the suite's name, the file's stem (table5)",
    "title": "the paper's caption",
    "tasks": "the paper's columns, as task names (lwail envs)",
    "columns": "the paper's column headers, one per task (optional)",
    "average": "whether the paper's table has an Average column (default false)",
    "seeds": "seed range, e.g. 0-4 (default 0-4)",
    "scale": "paper | quick | demo | smoke (default paper)",
    "note": "free text for the report (optional)",
    "curves": "curve.csv columns a figure plots (optional)",
    "rows": "the paper's rows, [[rows]] tables",
}
ROW_KEYS = {
    "label": "the paper's row name, exactly",
    "method": "a registered method (lwail methods); not with paper_only",
    "options": "config overrides, any field of the method's config (dotted keys for nested)",
    "paper_only": "true: a row the paper quotes from elsewhere; nothing is run (default false)",
    "note": "free text for the report (optional)",
}
RESERVED_OPTIONS = ("task", "seed", "scale", "device")
"""Set by the grid and the runner, never by a row."""


@dataclass(frozen=True)
class Row:
    label: str
    slug: str
    method: str | None
    options: Mapping[str, Any] = field(default_factory=dict)
    paper_only: bool = False
    note: str = ""


@dataclass(frozen=True)
class Suite:
    name: str
    title: str
    path: Path
    tasks: tuple[str, ...]
    columns: tuple[str, ...]
    rows: tuple[Row, ...]
    average: bool = False
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    scale: str = "paper"
    note: str = ""
    curves: tuple[str, ...] = ()

    @property
    def runnable(self) -> tuple[Row, ...]:
        return tuple(r for r in self.rows if not r.paper_only)

    def row(self, label_or_slug: str) -> Row:
        for row in self.rows:
            if label_or_slug in (row.label, row.slug):
                return row
        valid = ", ".join(repr(r.label) for r in self.rows)
        raise UserError(f"suite {self.name} has no row {label_or_slug!r}; its rows: {valid}")


@dataclass(frozen=True)
class Trial:
    """One run of the grid. `overrides` are typed config fields (dotted keys) of the row."""

    suite: str
    row: str
    slug: str
    method: str
    task: str
    seed: int
    scale: str
    overrides: Mapping[str, Any]
    out: Path

    @property
    def id(self) -> str:
        return f"{self.suite}/{self.scale}/{self.slug}/{self.task}/seed{self.seed}"

    @property
    def labels(self) -> dict[str, Any]:
        """What config.json records for the report to group by."""
        return {"suite": self.suite, "row": self.row, "scale": self.scale}


def slugify(label: str) -> str:
    """'LWAIL+TD3 (original)' -> 'lwail-td3-original': a row's folder name."""
    return re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")


def run_dir(storage: Path, suite: str, scale: str, slug: str, task: str, seed: int) -> Path:
    return Path(storage) / suite / scale / slug / task / f"seed{seed}"


def suite_root(storage: Path, suite: str, scale: str) -> Path:
    """Where a suite's runs at `scale` live, with its summary.json and Ray Tune's state."""
    return Path(storage) / suite / scale


def suite_names() -> list[str]:
    return sorted(p.stem for p in SUITES_DIR.glob("*.toml"))


def load_suite(name: str) -> Suite:
    """A suite by name (lwail/suites/NAME.toml) or by the path of a .toml file."""
    path = Path(name)
    if path.suffix != ".toml":
        names = suite_names()
        if name not in names:
            raise UserError(f"unknown suite {name!r}; valid: {', '.join(names)}")
        path = SUITES_DIR / f"{name}.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))  # TOML is UTF-8, always
    except OSError as exc:
        raise UserError(f"cannot read suite file {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise UserError(
            f"{path.name}: not valid TOML: byte {exc.start} is not UTF-8 ({exc.reason})"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path.name}: not valid TOML: {exc}") from None
    return parse_suite(data, path)


def _check_keys(data: Mapping[str, Any], valid: Mapping[str, str], where: str) -> None:
    for key in data:
        if key not in valid:
            raise UserError(f"{where}: unknown key {key!r}; valid: {', '.join(valid)}")


def _get(data: Mapping[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    value = data[key]
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise UserError(f"{where}: {key} must be a {names}, got {value!r}")
    return value


def _str_list(data: Mapping[str, Any], key: str, where: str) -> tuple[str, ...]:
    values = _get(data, key, list, where)
    if not all(isinstance(v, str) for v in values):
        raise UserError(f"{where}: {key} must be a list of strings, got {values!r}")
    return tuple(values)


def parse_suite(data: Mapping[str, Any], path: Path) -> Suite:
    """Check every key and value of a suite file's contents; the errors name the file."""
    from lwail.config import SCALES
    from lwail.tasks import all_tasks

    where = path.name
    _check_keys(data, SUITE_KEYS, where)
    for key in ("name", "title", "tasks", "rows"):
        if key not in data:
            raise UserError(f"{where}: missing key {key!r} ({SUITE_KEYS[key]})")
    name = _get(data, "name", str, where)
    if name != path.stem:
        raise UserError(f"{where}: name {name!r} must be the file's stem {path.stem!r}")
    tasks = _str_list(data, "tasks", where)
    if not tasks or len(set(tasks)) != len(tasks):
        raise UserError(f"{where}: tasks must be a non-empty list without repeats")
    for task in tasks:
        if task not in all_tasks():
            raise UserError(f"{where}: unknown task {task!r}; valid: {', '.join(all_tasks())}")
    columns = _str_list(data, "columns", where) if "columns" in data else tasks
    if len(columns) != len(tasks):
        raise UserError(f"{where}: columns has {len(columns)} names for {len(tasks)} tasks")
    seeds = parse_seeds(_get(data, "seeds", str, where)) if "seeds" in data else (0, 1, 2, 3, 4)
    scale = _get(data, "scale", str, where) if "scale" in data else "paper"
    if scale not in SCALES:
        raise UserError(f"{where}: unknown scale {scale!r}; valid: {', '.join(SCALES)}")
    raw_rows = _get(data, "rows", list, where)
    rows = tuple(_parse_row(raw, i, where) for i, raw in enumerate(raw_rows))
    if not rows:
        raise UserError(f"{where}: no rows")
    for attr in ("label", "slug"):
        seen = [getattr(r, attr) for r in rows]
        twice = sorted({s for s in seen if seen.count(s) > 1})
        if twice:
            raise UserError(f"{where}: rows share the {attr} {', '.join(map(repr, twice))}")
    return Suite(
        name=name,
        title=_get(data, "title", str, where),
        path=path,
        tasks=tasks,
        columns=columns,
        rows=rows,
        average=_get(data, "average", bool, where) if "average" in data else False,
        seeds=seeds,
        scale=scale,
        note=_get(data, "note", str, where) if "note" in data else "",
        curves=_str_list(data, "curves", where) if "curves" in data else (),
    )


def _parse_row(raw: Any, index: int, where: str) -> Row:
    if not isinstance(raw, dict):
        raise UserError(f"{where}: rows[{index}] must be a table ([[rows]])")
    if "label" not in raw:
        raise UserError(f"{where}: rows[{index}]: missing key 'label' ({ROW_KEYS['label']})")
    label = _get(raw, "label", str, f"{where}: rows[{index}]")
    here = f"{where}: row {label!r}"
    _check_keys(raw, ROW_KEYS, here)
    paper_only = _get(raw, "paper_only", bool, here) if "paper_only" in raw else False
    if paper_only and ("method" in raw or "options" in raw):
        raise UserError(f"{here}: a paper_only row runs nothing; it takes no method or options")
    if not paper_only and "method" not in raw:
        raise UserError(f"{here}: missing key 'method' (or paper_only = true)")
    options = _get(raw, "options", dict, here) if "options" in raw else {}
    for key in options:
        if key.split(".")[0] in RESERVED_OPTIONS:
            raise UserError(f"{here}: options cannot set {key!r}; the grid sets task and seed")
    return Row(
        label=label,
        slug=slugify(label),
        method=None if paper_only else _get(raw, "method", str, here),
        options=options,
        paper_only=paper_only,
        note=_get(raw, "note", str, here) if "note" in raw else "",
    )


def select_rows(
    suite: Suite, methods: Sequence[str] | None = None, rows: Sequence[str] | None = None
) -> list[Row]:
    """The runnable rows in the slice: rows whose method is in `methods` and whose label (or
    slug) is in `rows` (None: no condition). A name that matches nothing is an error."""
    chosen = list(suite.runnable)
    if methods is not None:
        known = sorted({r.method for r in chosen if r.method})
        for name in methods:
            if name not in known:
                raise UserError(
                    f"suite {suite.name} has no row with method {name!r}; "
                    f"its methods: {', '.join(known)}"
                )
        chosen = [r for r in chosen if r.method in methods]
    if rows is not None:
        wanted = {suite.row(name).label for name in rows}
        for name in wanted:
            if suite.row(name).paper_only:
                raise UserError(
                    f"row {name!r} of suite {suite.name} is paper_only; it runs nothing"
                )
        chosen = [r for r in chosen if r.label in wanted]
    return chosen


def plan(
    suite: Suite,
    *,
    scale: str | None = None,
    seeds: Sequence[int] | None = None,
    methods: Sequence[str] | None = None,
    tasks: Sequence[str] | None = None,
    rows: Sequence[str] | None = None,
    storage: Path = DEFAULT_STORAGE,
) -> list[Trial]:
    """The grid (selected rows x tasks x seeds) as trials, every config built and validated.

    A row whose method is not registered (yet) is an error naming it, unless the slice
    (`methods`, `rows`) leaves that row out."""
    from lwail.config import SCALES, validate
    from lwail.experiments.registry import all_methods

    scale = scale or suite.scale
    if scale not in SCALES:
        raise UserError(f"unknown scale {scale!r}; valid: {', '.join(SCALES)}")
    for task in tasks or ():
        if task not in suite.tasks:
            raise UserError(
                f"suite {suite.name} has no task {task!r}; its tasks: {', '.join(suite.tasks)}"
            )
    chosen = select_rows(suite, methods, rows)
    registry = all_methods()
    missing = [r for r in chosen if r.method not in registry]
    if missing:
        runnable = sorted({r.method for r in chosen if r.method in registry})
        hint = f"; run the others with --methods {','.join(runnable)}" if runnable else ""
        raise UserError(
            f"suite {suite.name}: not implemented yet: "
            + ", ".join(f"{r.method} (row {r.label!r})" for r in missing)
            + f" (lwail methods lists what is){hint}"
        )
    trials = []
    for row in chosen:
        method = registry[row.method]
        where = f"{suite.path.name}: row {row.label!r}: options"
        overrides = typed_overrides(row.options, method.config(scale), where)
        for task in [t for t in suite.tasks if tasks is None or t in tasks]:
            for seed in seeds if seeds is not None else suite.seeds:
                config = method.config(scale, **overrides, task=task, seed=seed)
                try:
                    validate(config)
                except UserError as exc:
                    raise UserError(f"{where}: {exc}") from None
                trials.append(
                    Trial(
                        suite=suite.name,
                        row=row.label,
                        slug=row.slug,
                        method=row.method,
                        task=task,
                        seed=seed,
                        scale=scale,
                        overrides=overrides,
                        out=run_dir(storage, suite.name, scale, row.slug, task, seed),
                    )
                )
    return trials
