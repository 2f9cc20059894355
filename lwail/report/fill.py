"""Tables generated into Markdown documents from run folders: `lwail report --fill FILE ...`.

A document marks each generated table with a pair of HTML comments, which Markdown hides:

    <!-- lwail table KIND key=value ... -->
    (the table: rewritten by every fill)
    <!-- end lwail table -->

`fill(path)` rewrites what lies between each pair from the runs its marker names, so that every
number in those tables comes from a run folder (tests/test_fill.py holds the committed documents
to it). The kinds:

  grid      rows x tasks at one seed (`seed=`, default 0). `value=final` (the default) with a
            line for the experts' own scores and a mark on runs whose ICVF encoder is short of
            its budget; `value=best` (the best evaluation and its step); `value=critic` (LWAIL's
            critic estimate at its first and last update, `critic_gap`)
  seeds     rows x seeds on one task (`task=`, default hopper): each seed's final score and
            their mean; the rows with more than one seed there
  curves    every evaluation of one row's seeds on one task (`row=`, `task=`), and their mean
  runs      the runs named (`runs=PATH,PATH`, relative to the document): `columns=` of final,
            best (its step), ratio (final / best), wall time, critic (estimate), pseudo (the
            mean pseudo-reward of the last evaluations); all by default
  commands  every run, with the command that makes its config, rebuilt from its config.json

Every kind reads the runs under `from=PATH[,PATH]` (relative to the document's folder; default
that folder). `rows=` orders the rows (rows it does not name follow, sorted); `tasks=` picks and
orders the task columns. A run's row is the folder two above it (ROW/TASK/seedN: the layout of
`lwail train` and of a suite). Its final score is `frame.final_scores`'s: the one definition.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pandas as pd

from lwail.errors import UserError, choose
from lwail.report.cells import EMBEDDINGS
from lwail.report.frame import FINAL_EVALS, NO_SUITE, counted, final_scores, load_results

BEGIN = re.compile(r"^<!-- lwail table (\w+)((?: [\w-]+=\S+)*) -->$")
END = "<!-- end lwail table -->"
KINDS = ("grid", "seeds", "curves", "runs", "commands")
TASKS = ("hopper", "halfcheetah", "walker2d", "ant-no-contacts", "ant")
"""Task columns in the paper's order; other tasks follow, sorted."""
UNTRAINED = "†"
"""The mark of a score made on an ICVF encoder short of its task's budget."""
CRITIC_KEY = "critic/wasserstein"
"""LWAIL's critic estimate in train.csv: mean tanh f(expert) - mean tanh f(agent)."""


@dataclass(frozen=True)
class Marker:
    """One generated table: its kind and its parameters, as the document's marker gives them."""

    kind: str
    params: dict[str, str]

    def names(self, key: str) -> list[str] | None:
        value = self.params.get(key)
        return None if value is None else value.split(",")


def fill(path: Path) -> int:
    """Rewrite every generated table of the Markdown file at `path`; the count of tables."""
    text, count = filled(path)
    Path(path).write_text(text)
    return count


def filled(path: Path) -> tuple[str, int]:
    """The text of the Markdown file at `path` with its generated tables made anew from the
    runs, and their count. A file without one, or a marker without its end, is refused."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path} is not a file")
    lines = path.read_text().splitlines()
    out: list[str] = []
    count, index = 0, 0
    while index < len(lines):
        line = lines[index]
        out.append(line)
        index += 1
        found = BEGIN.match(line)
        if not found:
            continue
        try:
            end = lines.index(END, index)
        except ValueError:
            raise UserError(f"{path}: the table at line {index} has no `{END}`") from None
        out += render(parse(found, path, index), path.parent)
        out.append(END)
        index = end + 1
        count += 1
    if not count:
        raise UserError(f"{path} has no generated tables (`<!-- lwail table KIND ... -->`)")
    return "\n".join(out) + "\n", count


def parse(found: re.Match[str], path: Path, line: int) -> Marker:
    kind = found.group(1)
    choose(f"table kind ({path}, line {line})", kind, KINDS)
    params = dict(part.split("=", 1) for part in found.group(2).split())
    return Marker(kind, params)


def render(marker: Marker, folder: Path) -> list[str]:
    """The lines of one table (a Markdown table and, for some kinds, a line under it)."""
    roots = [(folder / name).resolve() for name in marker.names("from") or ["."]]
    found = [scored(root) for root in roots]
    if all(runs.empty for runs in found):
        raise UserError(f"no counted runs under {', '.join(map(display, roots))}")
    runs = pd.concat([runs for runs in found if not runs.empty], ignore_index=True)
    if marker.kind == "grid":
        return grid(runs, marker)
    if marker.kind == "seeds":
        return seeds(runs, marker)
    if marker.kind == "curves":
        return curves(runs, marker)
    if marker.kind == "runs":
        wanted = [(folder / name).resolve() for name in marker.names("runs") or []]
        return runs_table(runs, wanted, marker.names("columns"))
    return commands(runs)


@cache
def scored(root: Path) -> pd.DataFrame:
    """One row per counted run under `root`: `final_scores`'s columns and `path` (the folder),
    `slug` (its row), `best`, `best_step`, `first` (the step-0 score), `wall_min`, `pseudo`
    (the mean pseudo-reward of its last FINAL_EVALS evaluations), `critic` (`critic_gap`),
    `untrained` (`untrained_icvf`), `curve` (its evaluations: step, normalized_score)."""
    frame = load_results(root)
    scores = final_scores(frame)
    if scores.empty:
        return scores
    curves = counted(frame).sort_values(["run", "step"], ignore_index=True)
    by_run = curves.groupby("run", sort=True)
    best = curves.loc[by_run["normalized_score"].idxmax()].set_index("run")
    scores = scores.set_index("run")
    scores["best"] = best["normalized_score"]
    scores["best_step"] = best["step"].astype(int)
    scores["first"] = by_run["normalized_score"].first()
    scores["pseudo"] = by_run.tail(FINAL_EVALS).groupby("run")["pseudo_reward"].mean()
    last_wall = by_run["wall_time_s"].max()
    scores["wall_min"] = scores["wall_s"].fillna(last_wall) / 60
    scores["curve"] = pd.Series({run: c[["step", "normalized_score"]] for run, c in by_run})
    scores = scores.reset_index()
    scores["path"] = [root / run for run in scores["run"]]
    scores["slug"] = [path.parent.parent.name for path in scores["path"]]
    scores["critic"] = [
        critic_gap(p, m) for p, m in zip(scores["path"], scores["method"], strict=True)
    ]
    untrained = [untrained_icvf(json.loads(c)) for c in scores["config"]]
    scores["untrained"] = pd.Series(untrained, index=scores.index, dtype=object)
    return scores


def critic_gap(run: Path, method: str) -> str:
    """LWAIL's critic estimate at its first and last update, `first -> last`: -2 is a critic
    that tells every agent pair from the expert's, 0 one that cannot tell them apart. Blank for
    methods without LWAIL's critic (WDAIL logs the same key with the other sign and scale)."""
    path = run / "train.csv"
    if not method.startswith("lwail") or not path.is_file():
        return ""
    train = pd.read_csv(path)
    if CRITIC_KEY not in train.columns:
        return ""
    values = train[CRITIC_KEY].dropna()
    if values.empty:
        return ""
    return f"{values.iloc[0]:.2f} -> {values.iloc[-1]:.2f}"


def untrained_icvf(config: dict) -> int | None:
    """The steps of the run's ICVF encoder when its check failed or, for a run that records no
    check, when they fall short of the task's budget (`lwail.tasks.ICVF_STEPS`; no encoder
    short of it passes `lwail icvf check`: lwail/bundled/encoders/README.md). None for a run on
    a trained ICVF encoder, on another embedding or on none."""
    from lwail.tasks import ICVF_STEPS

    encoder = config.get("encoder")
    if encoder is None or encoder in EMBEDDINGS:
        return None
    steps = config.get("encoder_steps") or config.get("icvf_steps")
    check = config.get("encoder_check")
    if isinstance(check, dict):
        return None if check.get("passes") else steps
    return steps if isinstance(steps, int) and steps < ICVF_STEPS else None


def ordered(present: set[str], first: list[str] | None) -> list[str]:
    """`first`'s names that are present, then the other present names, sorted."""
    head = [name for name in first or [] if name in present]
    return head + sorted(present - set(head))


def task_order(present: set[str], tasks: list[str] | None) -> list[str]:
    if tasks is not None:
        return [task for task in tasks if task in present]
    return ordered(present, list(TASKS))


def one_per_cell(runs: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """One run per (keys): a suite's run before a plain `lwail train` one (a learning check
    and the grid's run of the same config), then the first folder."""
    order = runs.assign(plain=runs["suite"] == NO_SUITE).sort_values(["plain", "run"])
    return order.drop_duplicates(keys)


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def number(value: float) -> str:
    return "" if value is None or math.isnan(value) else f"{value:.1f}"


def steps_text(steps: int) -> str:
    return f"{steps / 1000:g}k" if steps >= 1000 else str(steps)


def grid(runs: pd.DataFrame, marker: Marker) -> list[str]:
    value = marker.params.get("value", "final")
    choose("grid value", value, ("final", "best", "critic"))
    seed = int(marker.params.get("seed", 0))
    runs = one_per_cell(runs[runs["seed"] == seed], ["slug", "task"])
    if value == "critic":
        runs = runs[runs["critic"] != ""]
    tasks = task_order(set(runs["task"]), marker.names("tasks"))
    runs = runs[runs["task"].isin(tasks)]
    cell = {(r.slug, r.task): r for r in runs.itertuples()}
    rows = []
    if value == "final":
        rows.append(["expert", *(span(runs[runs["task"] == t]["expert_score"]) for t in tasks)])
        rows.append(["step 0", *(span(runs[runs["task"] == t]["first"]) for t in tasks)])
    for slug in ordered(set(runs["slug"]), marker.names("rows")):
        rows.append([slug, *(cell_text(cell.get((slug, task)), value) for task in tasks)])
    lines = table(["row", *tasks], rows)
    marked = sorted({s for s in runs["untrained"] if s is not None})
    if value == "final" and marked:
        steps = ", ".join(steps_text(s) for s in marked)
        lines += [
            "",
            f"{UNTRAINED}: on an ICVF encoder of {steps} steps; none that short passes "
            "`lwail icvf check`.",
        ]
    return lines


def cell_text(run: object, value: str) -> str:
    if run is None:
        return ""
    if value == "critic":
        return run.critic
    if value == "best":
        return f"{run.best:.1f} ({steps_text(run.best_step)})"
    mark = "" if run.untrained is None else f" {UNTRAINED}"
    return f"{run.final:.1f}{mark}"


def span(values: pd.Series) -> str:
    """One number, or the range of them (the expert's score where its data were recorded more
    than once; the untrained policy's score at step 0 over the runs of a column)."""
    values = values.dropna().astype(float)
    if values.empty:
        return ""
    low, high = f"{values.min():.1f}", f"{values.max():.1f}"
    return low if low == high else f"{low} to {high}"


def seeds(runs: pd.DataFrame, marker: Marker) -> list[str]:
    task = marker.params.get("task", "hopper")
    runs = one_per_cell(runs[runs["task"] == task], ["slug", "seed"])
    counts = runs.groupby("slug")["seed"].nunique()
    several = set(counts[counts > 1].index)
    runs = runs[runs["slug"].isin(several)]
    numbers = sorted(int(s) for s in set(runs["seed"]))
    rows = []
    for slug in ordered(several, marker.names("rows")):
        mine = runs[runs["slug"] == slug].set_index("seed")
        cells = [cell_text(mine.loc[s] if s in mine.index else None, "final") for s in numbers]
        rows.append([slug, *cells, f"{mine['final'].mean():.1f} ({len(mine)})"])
    return table(["row", *(f"seed {s}" for s in numbers), "mean (seeds)"], rows)


def curves(runs: pd.DataFrame, marker: Marker) -> list[str]:
    task, slug = marker.params.get("task", "hopper"), marker.params.get("row")
    if slug is None:
        raise UserError("a curves table needs row=ROW")
    mine = one_per_cell(runs[(runs["task"] == task) & (runs["slug"] == slug)], ["seed"])
    mine = mine.sort_values("seed")
    columns = {
        f"seed {int(r.seed)}": r.curve.set_index("step")["normalized_score"]
        for r in mine.itertuples()
    }
    frame = pd.DataFrame(columns)
    frame["mean"] = frame.mean(axis=1, skipna=False)
    rows = [
        [str(int(step)), *(number(v) for v in values)]
        for step, values in zip(frame.index, frame.to_numpy(), strict=True)
    ]
    return table(["step", *frame.columns], rows)


RUN_COLUMNS = {
    "final": "final",
    "best": "best (step)",
    "ratio": "final / best",
    "wall": "wall",
    "critic": "critic, first -> last",
    "pseudo": "pseudo-reward, last 3",
}
"""The columns a `runs` table may show (`columns=`, default all), by key."""


def runs_table(runs: pd.DataFrame, wanted: list[Path], columns: list[str] | None) -> list[str]:
    keys = columns or list(RUN_COLUMNS)
    for key in keys:
        choose("runs column", key, tuple(RUN_COLUMNS))
    by_path = {Path(p): r for p, r in zip(runs["path"], runs.itertuples(), strict=True)}
    rows = []
    for path in wanted:
        run = by_path.get(path)
        if run is None:
            raise UserError(f"no counted run at {display(path)}")
        cells = {
            "final": f"{run.final:.1f}",
            "best": f"{run.best:.1f} ({run.best_step})",
            "ratio": f"{run.final / run.best:.2f}" if run.best > 0 else "",
            "wall": f"{run.wall_min:.0f} min",
            "critic": run.critic,
            "pseudo": "" if pd.isna(run.pseudo) else f"{run.pseudo:.3f}",
        }
        rows.append([display(path), *(cells[key] for key in keys)])
    return table(["run", *(RUN_COLUMNS[key] for key in keys)], rows)


def commands(runs: pd.DataFrame) -> list[str]:
    rows = []
    for run in runs.sort_values("path").itertuples():
        record = json.loads((run.path / "config.json").read_text())
        icvf = "" if run.untrained is None else steps_text(run.untrained)
        note = ""
        if record.get("renamed_from"):  # its first word is the old name, the rest why
            note = f"made as `{str(record['renamed_from']).split()[0]}`"
        elif record.get("reused_from"):
            note = f"a copy of {record['reused_from']}"
        expert = "" if pd.isna(run.expert_score) else f"{run.expert_score:.1f}"
        rows.append(
            [
                display(run.path),
                f"`{command(run.path, record)}`",
                str(record.get("commit") or ""),
                icvf,
                expert,
                note,
            ]
        )
    header = ["run", "command", "commit", "untrained ICVF (steps)", "expert", "note"]
    return table(header, rows)


def command(path: Path, record: dict) -> str:
    """The command that makes the config `record` (a config.json) holds, at its commit: a
    suite's trial where the folder is where the runner puts it, else `lwail train`."""
    config, labels = record["config"], record.get("labels") or {}
    task, seed, scale = config["task"], config["seed"], config.get("scale") or "quick"
    parts = path.parts
    if labels.get("suite") and parts[-5:-3] == (labels["suite"], labels.get("scale", scale)):
        return (
            f"lwail suite run {labels['suite']} --scale {scale} --rows {parts[-3]} "
            f"--tasks {task} --seeds {seed} --out {display(path.parents[4])}"
        )
    words = ["lwail train", record["method"], f"--task {task} --seed {seed} --scale {scale}"]
    encoder = config.get("encoder")
    if isinstance(encoder, str) and encoder.endswith(".pt"):
        words.append(f"--encoder {encoder}")
    threads = (record.get("machine") or {}).get("threads")
    if threads not in (None, 1):
        words.append(f"--threads {threads}")
    words.append(f"--out {display(path)}")
    return " ".join(words)


def display(path: Path) -> str:
    """`path` relative to the project it lies in (the nearest folder above it holding a
    pyproject.toml: where the commands run), else as it is."""
    path = Path(path).resolve()
    for folder in path.parents:
        if (folder / "pyproject.toml").is_file():
            return path.relative_to(folder).as_posix()
    return path.as_posix()
