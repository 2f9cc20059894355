"""The report's sections, each built from the frame's runs, the paper's cells and the verdicts:
the title page (summary and verdicts), a section per paper table, Figures 8-9, the maze2d heat
map, the runs' own grids, provenance and cost, the data files, the runs not counted.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from lwail.report import provenance
from lwail.report.cells import FIGURES, cell_matches, one_per_seed, paper_grids
from lwail.report.context import Context, after_budget, longer_runs
from lwail.report.document import Block, Plot, Section, Table, Text
from lwail.report.export import DATA_FILES
from lwail.report.figures import learning_curves, pseudo_reward_figure, reward_heatmap
from lwail.report.frame import FINAL_EVALS, NO_SUITE, counted, skipped
from lwail.report.heatmap import ExpertPath, NotDrawable, expert_path, map_values, maze_of
from lwail.report.paper import PaperTable
from lwail.report.stats import CONFIDENCE, MIN_SEEDS
from lwail.report.tables import (
    PAPER_STEPS,
    TASK_ORDER,
    Budget,
    Grid,
    TableView,
    at_budget,
    budgets,
    cells_grid,
    frame_grid,
    has_iqm,
    iqm_grid,
    paper_spec,
    runs_spec,
    table_cells,
)
from lwail.report.verdicts import CLAIMS, CRITERION, Claim, Verdict, budget_text

if TYPE_CHECKING:
    from lwail.envs.maze2d import Layout

FINAL = (
    f"A run's final score is the mean D4RL-normalized score of its last {FINAL_EVALS} "
    "evaluations (each the mean over that evaluation's deterministic episodes)."
)
HOW_TO_READ = f"""\
{FINAL} The tables of results/quick/README.md are made with the same definition.

Which runs fill a paper cell is decided from each run's recorded config, not from the suite \
that made it: a run fills every cell whose method, task and options it matches (the \
`lwail.report.cells` docstring has the rule). The default LWAIL run on Hopper thus fills row 1 \
of Tables 4-8 and the LWAIL rows of Figures 8 and 9.

A cell, ours beside the paper's:
- ours: with one seed its value and which seed; with two, their mean and each seed's value; \
from {MIN_SEEDS} seeds on, mean ± sample std (ddof=1) and the number of seeds. Then the \
budget the runs had (200k = 200,000 env steps).
- the paper's mean ± std, after 1M env steps (appendix Tables 4-10, lwail/report/paper/); \
Table 9's SMODICE, SAIL and ORIL are numbers the paper quotes from the SMODICE paper, at a \
budget it does not state, and are labelled so.
- Δ = ours - paper, only where our runs had the paper's budget (1M env steps at the paper \
scale). At a smaller budget no difference is shown: learning had not finished.
- {chr(8212)}: no complete run (never a zero). average: the mean of the row's task means, \
only when every task has a run, as the paper's Average.

IQM over tasks: the interquartile mean of a row's runs' final scores pooled over its tasks, \
on the seeds every task has, so that each task weighs the same (rliable's aggregate; \
computed with numpy and scipy, since rliable.library does not import beside pandas 3). With \
at most 3 runs the trim removes nothing and it is called a mean. It and its \
{CONFIDENCE:.0%} interval (stratified bootstrap over the runs of each task) are given only for \
a row with at least {MIN_SEEDS} seeds on every task: an IQM of one run a task keeps the \
middle tasks and drops the others, and would rank rows by which tasks those are. Below that, \
a table's evidence is its cells, task by task.

BC's "step" is a gradient batch (it trains the batches of imitation's benchmark), so its \
curves have axes of their own. Only runs whose status.json says complete count; the others \
are listed at the end with the reason."""


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()


def evaluations(runs: pd.DataFrame, filled: pd.DataFrame) -> pd.DataFrame:
    """The evaluation rows of every run in a paper cell, once per cell's table and row."""
    cells = filled[["run", "suite", "row"]]
    return runs.drop(columns=["suite", "row"]).merge(cells, on="run")


def expert_scores(scores: pd.DataFrame) -> dict[str, float]:
    """Per task column: the normalized score of the expert data its runs imitate (the median
    over runs that record it)."""
    recorded = scores.dropna(subset=["expert_score"])
    return recorded.groupby("column")["expert_score"].median().astype(float).to_dict()


def appendix_section(scores: pd.DataFrame) -> Section:
    """The paper's Tables 2 (random data) and 3 (hyperparameters) beside ours
    (`lwail.report.appendix`)."""
    from lwail.report import appendix

    measured = (
        "Ours: `python bench/random_data_stats.py` measured the project's own random data "
        "(`lwail data random TASK`: uniform-random actions), in "
        f"`{appendix.RANDOM_DATA_STATS.as_posix()}`"
    )
    if not appendix.measured_random_data():
        measured += ", which is not here: not measured"
    blocks: list[Block] = [
        Table(
            "Table 2: the random data ICVF trains on, ours beside D4RL's (normalized return: "
            f"mean ± std over episodes). {measured}",
            appendix.random_data_grid(scores),
        ),
        Table(
            "Table 3: LWAIL's hyperparameters, the paper's beside those the counted LWAIL runs "
            "ran with (their config.json, else the typed config's default at their scale)",
            appendix.hyperparameter_grid(scores),
        ),
    ]
    return Section("Tables 2 and 3: random data and hyperparameters", blocks)


def verdicts_section(found: list[Verdict]) -> Section:
    """Every comparison of every claim, with what it rests on, and the criterion."""
    blocks: list[Block] = [Text(f"**Criterion.** {CRITERION}")]
    if any(v.outcomes for v in found):
        blocks.append(
            Table("Each comparison: n, each task's sign, the interval", verdict_grid(found))
        )
    return Section("Verdicts, comparison by comparison", blocks)


def _without_runs(columns: tuple[str, ...], runs: pd.DataFrame) -> str:
    missing = [c for c in columns if c not in set(runs["column"])]
    return f" No run yet on {', '.join(missing)}." if missing else ""


def verdict_grid(found: list[Verdict]) -> Grid:
    rows = [
        [[o.comparison], [o.brief], [budget_text(v.budget)], [o.detail]]
        for v in found
        for o in v.outcomes
    ]
    return Grid(["comparison", "verdict", "at", "on what"], rows)


def claim_text(claim: Claim, found: list[Verdict]) -> Text:
    ours = "; ".join(f"{v.verdict} ({budget_text(v.budget)})" for v in found) or "untested"
    return Text(f"**The paper's claim:** {claim.text}. **Ours:** {ours}.")


def table_section(
    table: PaperTable,
    views: list[TableView],
    found: list[Verdict],
    curves: pd.DataFrame,
    experts: dict[str, float],
) -> Section:
    """A paper table at each budget its runs had (the paper's values alone before any run):
    the cells, the IQM per row, the comparisons of its claim and the learning curves."""
    claim = next(c for c in CLAIMS if c.suite == table.name)
    section = Section(table.title, [claim_text(claim, found)])
    spec = paper_spec(table)
    if not views:
        nothing = pd.DataFrame(columns=["row", "column", "seed", "final"])
        grid = cells_grid(table_cells(nothing, spec), spec, Budget("paper", PAPER_STEPS))
        caption = f"{table.title}: the paper's values; no run of ours fills these cells yet"
        section.blocks.append(Table(caption, grid))
    for view in views:
        budget = view.budget
        caption = f"{table.title}: ours at {budget} beside the paper's at 1M env steps"
        if not budget.comparable:
            caption += " (no difference shown: the budgets differ)"
        section.blocks.append(Table(caption, cells_grid(view.cells, spec, budget)))
        iqm = f"{table.title}: IQM over tasks, {budget}"
        if has_iqm(view.runs, spec):
            section.blocks.append(Table(iqm, iqm_grid(view.runs, spec)))
        else:
            section.blocks.append(
                Text(f"**{iqm}:** not given: no row has {MIN_SEEDS} seeds on every task.")
            )
    if found and any(v.outcomes for v in found):
        title = f"{claim.title}: the claim's comparisons"
        section.blocks.append(Table(title, verdict_grid(found)))
    for view in views:
        mine = at_budget(curves[curves["suite"] == table.name], view.budget)
        title = f"{table.title.split(':')[0]}, {view.budget}"
        figure = learning_curves(mine, spec.rows, spec.columns, title, spec.paper, experts)
        caption = (
            f"{table.title}: normalized score over training, {view.budget}: each seed drawn "
            f"where a task has fewer than {MIN_SEEDS}, else mean ± std. Diamonds: the paper's "
            "value at its 1M steps; dotted: the expert data's own score."
            + _without_runs(spec.columns, mine)
        )
        name = slug(f"{table.name}-{view.budget.scale}-{view.budget.short}-curves")
        section.blocks.append(Plot(name, caption, figure))
    return section


PSEUDO_FIGURES = {
    "figure8": (
        "LWAIL's pseudo-reward with the sigmoid, sigmoid(-f), and without, -f (blue, left "
        "axis), against the true reward per step (gray, dashed, right axis) at each "
        "evaluation",
        (
            ("with sigmoid", "LWAIL", "pseudo_reward"),
            ("without sigmoid", "LWAIL", "pseudo_reward_raw"),
        ),
    ),
    "figure9": (
        "the pseudo-reward sigmoid(-f) of LWAIL with the ICVF embedding and without it (No "
        "Embedding: raw states), against the true reward per step",
        (("ICVF", "LWAIL", "pseudo_reward"), ("no ICVF", "No Embedding", "pseudo_reward")),
    ),
}
"""Each figure's caption and its variants: (label, the figure's row, the curve column)."""


def pseudo_reward_section(
    curves: pd.DataFrame, filled: pd.DataFrame, found: list[Verdict], shown: list[str]
) -> Section:
    """Figures 8 (with and without the sigmoid) and 9 (with and without ICVF) at each budget,
    per task, with each seed's correlation with the true reward and the figure's verdict."""
    section = Section("Figures 8 and 9: the pseudo-reward against the true reward")
    names = [name for name in FIGURES if name in shown]
    claims = {c.suite: c for c in CLAIMS}
    for name in names:
        section.blocks.append(claim_text(claims[name], [v for v in found if v.claim.suite == name]))
    figures = curves[curves["suite"].isin(names)]
    for budget in budgets(figures):
        for name in names:
            runs = at_budget(figures[figures["suite"] == name], budget)
            if runs.empty:
                continue
            what, variants = PSEUDO_FIGURES[name]
            drawn = [(label, runs[runs["row"] == row], col) for label, row, col in variants]
            verdict = next(v.verdict for v in found if v.claim.suite == name and v.budget == budget)
            title = f"{claims[name].title}, {budget}"
            caption = (
                f"{title}: {what}. r, \u03c1: each seed's Pearson and Spearman correlation of "
                "the two over its evaluations after the first critic update (the step-0 "
                "evaluation, before any update, with a pseudo-reward near 0.5, is left out of "
                "them, though drawn). An empty panel: no run of that variant yet. "
                f"Verdict: {verdict}."
            )
            figure = pseudo_reward_figure(drawn, _tasks(runs), title)
            plot = slug(f"{name}-{budget.scale}-{budget.short}")
            section.blocks.append(Plot(plot, caption, figure))
    if figures.empty:
        section.blocks.append(Text("Not drawn yet: no complete run fills their cells."))
    else:
        mine = filled[filled["suite"].isin(names)]
        caption = (
            "Each run's correlation with the true reward per step, over its evaluations after "
            "the first critic update (step 0 left out)"
        )
        section.blocks.append(Table(caption, r_grid(mine)))
    if any(v.outcomes for v in found):
        section.blocks.append(Table("The figures' comparisons", verdict_grid(found)))
    return section


def aggregate_section(curves: pd.DataFrame, filled: pd.DataFrame) -> Section:
    """rliable's figures for the paper's main comparisons (`lwail.report.aggregate`), on the
    tasks every one of their rows has runs on, at the first budget that has them."""
    from lwail.report import aggregate

    section = Section("Aggregate figures: score distributions, P(A > B), sample efficiency")
    here = budgets(filled)
    rows = aggregate.main_rows(at_budget(filled, here[0])) if here else {}
    tasks = aggregate.common_tasks(rows)
    if not tasks:
        section.blocks.append(Text("Not drawn: no task has runs of all the main rows."))
        return section
    seeds = min(len(g) for r in rows.values() for g in aggregate.task_groups(r, tasks))
    on = (
        f"Tasks {', '.join(tasks)}, {here[0]}; the rows of Tables 5, 7 and 8 that have runs "
        f"there ({', '.join(rows)}); the fewest seeds a task of a row: {seeds}. Bands: "
        f"{CONFIDENCE:.0%} stratified bootstrap (each task's runs resampled on their own); a "
        "task with one seed adds no width, so at one seed a task a band is the point itself "
        "and nothing can be read from the gaps between rows."
    )
    section.blocks.append(Text(on))
    evaluations = curves[curves["run"].isin(set(filled["run"]))].drop_duplicates(["run", "step"])
    section.blocks.append(
        Plot(
            "aggregate-profiles",
            "Score distributions (performance profiles): the share of each row's runs above "
            "each normalized score, averaged over tasks. " + on,
            aggregate.profiles_figure(rows, tasks),
        )
    )
    poi = aggregate.improvement_figure(rows, tasks)
    if poi is not None:
        section.blocks.append(
            Plot(
                "aggregate-improvement",
                "Probability of improvement P(LWAIL > B), averaged over tasks (rliable's): "
                "0.5 is a tie. Hollow: no interval (a task with fewer than 2 seeds on a side).",
                poi,
            )
        )
    section.blocks.append(
        Plot(
            "aggregate-sample-efficiency",
            "Sample efficiency: the IQM over tasks and runs of each row's normalized score at "
            f"every {aggregate.STEP_GRID // 1000}k env steps. " + on,
            aggregate.efficiency_figure(evaluations, rows, tasks),
        )
    )
    return section


def _tasks(runs: pd.DataFrame) -> list[str]:
    return [t for t in TASK_ORDER if t in set(runs["column"])]


def r_grid(filled: pd.DataFrame) -> Grid:
    """Per run in Figures 8-9: Pearson r and Spearman rho of its pseudo-reward, with and
    without the sigmoid, with the true reward per step over its evaluations after the first
    critic update (`frame.final_scores`)."""
    rows = []
    for run in filled.sort_values(["suite", "row", "run"]).itertuples():
        both = [
            run.r_pseudo_reward,
            run.rho_pseudo_reward,
            run.r_pseudo_reward_raw,
            run.rho_pseudo_reward_raw,
        ]
        shown = ["n/a" if pd.isna(x) else f"{x:.2f}" for x in both]
        rows.append([[run.suite], [run.row], [run.run], [str(run.seed)], *([x] for x in shown)])
    header = ["figure", "row", "run", "seed", "r, sigmoid(-f)", "\u03c1, sigmoid(-f)", "r, -f"]
    return Grid([*header, "\u03c1, -f"], rows)


def heatmap_section(scores: pd.DataFrame, results: Path) -> Section:
    """Section 4.1's heat map for each counted maze2d LWAIL run, with the expert's path over it,
    from what its folder holds (`lwail.report.heatmap.map_values`); one line for a run whose
    map cannot be drawn from it."""
    section = Section("Maze2d reward heat map (section 4.1)")
    is_maze = scores["task"].map(lambda task: maze_of(task) is not None).astype(bool)
    mazes = scores[is_maze & scores["method"].str.startswith("lwail")]
    if mazes.empty:
        section.blocks.append(Text("Not drawn: no counted maze2d LWAIL run in these results."))
        return section
    drawn: list[Block] = []
    for run in mazes.itertuples():
        maze = _layout(run.task)
        try:
            found = map_values(results / run.run, maze)
        except NotDrawable as why:  # what the folder and the repository lack, in one line
            drawn.append(Text(f"`{run.run}`: not drawn; the map needs a rerun of this run: {why}."))
            continue
        path = found.expert or expert_path(json.loads(run.config))
        paths = path.paths if isinstance(path, ExpertPath) else []
        title = f"{run.task}: {run.method}, seed {run.seed}"  # the caption names the folder
        figure = reward_heatmap(found.values, maze, found.per_cell, title, paths)
        if isinstance(path, ExpertPath):
            expert = (
                f"White: the expert path, {path.source}; its consecutive states are "
                f"{path.step:.3f} m apart on average (a cell is 1 m), at {path.speed:.2f} m/s."
            )
        else:
            expert = f"The expert path is not drawn: {path}."
        caption = (
            f"Pseudo-reward of `{run.run}`'s final critic over {run.task}, from "
            f"{found.source}. {expert}"
        )
        drawn.append(Plot(slug(f"heatmap-{run.run}"), caption, figure))
    if any(isinstance(block, Plot) for block in drawn):
        section.blocks.append(Text(HEATMAP_SLICE))
    section.blocks += drawn
    return section


HEATMAP_SLICE = (
    "What the map shows: the final critic's pseudo-reward sigmoid(-f(phi(s), phi(s'))) at "
    "s = s' = (x, y, 0, 0), the ball at rest at each point, over the free cells. The critic "
    "reads a pair of 4-dim states and a picture shows two numbers; this slice lets the reward "
    "vary with position alone, and is close to the pairs the critic saw where consecutive "
    "states lie a small fraction of a cell apart (the caption gives the expert's mean step and "
    "speed, to judge the at-rest slice by)."
)


def _layout(task: str) -> Layout:
    """The maze of a maze2d task (imported on use: lwail.envs.maze2d loads gymnasium-robotics)."""
    from lwail.envs.maze2d import layout

    return layout(maze_of(task))


def own_grids(scores: pd.DataFrame) -> list[tuple[str, str, pd.DataFrame]]:
    """The runs' own grids that are not the paper's, as (name, title, final scores with `row`
    and `column`): each suite file a run's labels name, filled as paper cells are, by config
    (`cells.cell_matches`: whichever command made a run), one run per seed; then the runs that
    no grid matches and no paper table's suite made, by method and setting (a run whose cell
    another folder of its seed fills is in neither: `passed_over`). Columns are tasks, not the
    paper's columns: `ant` (105 dims) and `ant-no-contacts` (27) are apart."""
    from lwail.experiments.suites import load_suite

    by_task, names, matches, filled = _own_cells(scores)
    grids = []
    for name in names:
        mine = filled[filled["suite"] == name]
        seeds = mine.groupby(["row", "column"])["seed"].nunique()
        many = f"{seeds.min()}" if seeds.min() == seeds.max() else f"{seeds.min()}-{seeds.max()}"
        title = (
            f"{load_suite(name).title} ({mine['row'].nunique()} rows on "
            f"{mine['column'].nunique()} tasks, {many} seed{'s' if seeds.max() > 1 else ''} a cell)"
        )
        grids.append((name, title, mine))
    # a run that matches a grid's cell another folder of its seed fills is not "unplaced"
    unplaced = ~scores["run"].isin(matches["run"]) & ~scores["suite"].isin(paper_grids())
    rest = by_task[unplaced]
    if not rest.empty:
        title = "Runs that no grid takes, by method and setting"
        grids.append((NO_SUITE, title, rest.assign(row=rest["setting"])))
    return grids


def _own_cells(
    scores: pd.DataFrame,
) -> tuple[pd.DataFrame, tuple[str, ...], pd.DataFrame, pd.DataFrame]:
    """(the runs with their task as column, the suite files their labels name that are not
    the paper's, the runs' matches of those files' cells, the runs filling them: one a seed)."""
    from lwail.experiments.suites import suite_names

    by_task = scores.assign(column=scores["task"])
    names = tuple(sorted(set(scores["suite"]) - set(paper_grids()) - {NO_SUITE}))
    names = tuple(n for n in names if n in suite_names())
    matches = cell_matches(by_task, names) if names else by_task.iloc[:0]
    return by_task, names, matches, one_per_seed(matches)


def passed_over(scores: pd.DataFrame) -> list[str]:
    """'`evidence/quick/gail/hopper/seed0` (`gail/hopper/seed0` fills its cell of evidence)':
    each run matching a cell of the runs' own grids that another folder of its seed fills."""
    _, _, matches, filled = _own_cells(scores)
    cell = ["suite", "row", "column", "scale", "budget", "seed"]
    fills = filled.set_index(cell)["run"]
    lines = []
    for run in matches[~matches["run"].isin(filled["run"])].itertuples():
        key = tuple(getattr(run, c) for c in cell)
        lines.append(f"`{run.run}` (`{fills[key]}` fills its cell of {run.suite})")
    return sorted(set(lines))


def other_grids_section(
    scores: pd.DataFrame, frame: pd.DataFrame, context: Context | None = None
) -> Section:
    """The runs' own grids (`own_grids`), with learning curves per task; with a `context`, its
    longer runs of the same rows behind the curves, and what they show after the grid's budget
    for the suite's first row."""
    from lwail.experiments.suites import load_suite

    section = Section("Our other grids: every run by the suite it matches")
    runs = counted(frame)
    experts = expert_scores(scores.assign(column=scores["task"]))
    grids = own_grids(scores)
    for name, title, mine in grids:
        suite = load_suite(name) if name != NO_SUITE else None
        spec = runs_spec(name, title, mine)
        if suite is not None:
            present = [r.label for r in suite.rows if r.label in set(mine["row"])]
            tasks = [t for t in suite.tasks if t in set(mine["column"])]
            spec = replace(spec, rows=tuple(present), columns=tuple(tasks))
        here_budgets = budgets(mine)
        for budget in here_budgets:
            here = at_budget(mine, budget)
            caption = f"{title}: final scores, {budget}"
            section.blocks.append(Table(caption, cells_grid(table_cells(here, spec), spec, budget)))
            curves = runs.drop(columns=["row", "column"]).merge(
                here[["run", "row", "column"]], on="run"
            )
            longer = longer_runs(context.frame, here, budget) if context else None
            if longer is not None:
                longer = longer.assign(column=longer["task"])
            short = f"{name if name != NO_SUITE else 'no grid'}, {budget}"
            figure = learning_curves(curves, spec.rows, spec.columns, short, None, experts, longer)
            plot = (
                f"{title}: normalized score over training, {budget}: each seed drawn where a "
                f"task has fewer than {MIN_SEEDS}, else mean ± std; dotted: the expert data's "
                "own score, where a row imitates."
            )
            if context and longer is not None and not longer.empty:
                plot += (
                    f" Dashed, behind them: the longer runs of the same methods and settings "
                    f"in `{context.folder}` ({', '.join(sorted(longer['run'].unique()))}), "
                    "with their own expert data and encoder; the grey line marks this budget."
                )
            twice = [b.scale for b in here_budgets].count(budget.scale) > 1
            at = f"{budget.scale}-{budget.short}" if twice else budget.scale
            section.blocks.append(Plot(slug(f"{name}-{at}-curves"), plot, figure))
            if (
                suite
                and longer is not None
                and (after := after_budget(longer, suite.rows[0].label, budget))
            ):
                section.blocks.append(Text(after))
    if not grids:
        section.blocks.append(Text("None: every run was made by a paper table's suite."))
    duplicates = passed_over(scores)
    if duplicates:
        section.blocks.append(
            Text(
                "Passed over, as a cell takes one run a seed (the first folder): "
                f"{'; '.join(duplicates)}."
            )
        )
    return section


def provenance_section(
    scores: pd.DataFrame, matches: pd.DataFrame, filled: pd.DataFrame
) -> Section:
    if scores.empty:
        return Section("Provenance and cost", [Text("No counted runs.")])
    tasks = sorted(set(scores["task"]))
    blocks: list[Block] = [
        Table(
            "Every counted run: its setting (method and options that differ from its defaults), "
            "budget, evaluations, final score and the paper's tables (T) and figures (F) whose "
            "cells it fills (passed over: it matches them, but another folder's run of its "
            "seed fills them)",
            provenance.runs_grid(scores, matches, filled),
        ),
        Table(
            "Where each run was made: commit (tree dirty: tracked files had changed), machine, "
            "device, torch and python as its folder records them, threads, wall time",
            provenance.cost_grid(scores),
        ),
        Text(provenance.total_cost(scores)),
        Table(
            "Each task's expert data and its own normalized score, the ceiling of the runs "
            "imitating it (runs older than config.json's `expert_score` do not record it)",
            provenance.expert_grid(scores),
        ),
        Table(
            "ICVF encoders: the file, its training steps and data, as runs record them "
            "(`encoder_path`, `encoder_steps`, `encoder_dataset`; older runs do not)",
            provenance.encoder_grid(scores),
        ),
        Table(
            "The Wasserstein critic's input: concat is the paper's (phi(s), phi(s')), "
            "difference the release's (phi(s), phi(s') - phi(s))",
            provenance.input_form_grid(scores),
        ),
        Table(
            "Environments: ours (gymnasium 1.x, MuJoCo) beside the paper's (gym with "
            "mujoco-py, D4RL's v2 data)",
            provenance.env_grid(tasks),
        ),
        Table("Software the run folders record", provenance.run_versions_grid(scores)),
        Table(
            "Software on the machine that made this report (not necessarily the runs')",
            provenance.report_versions_grid(),
        ),
    ]
    return Section("Provenance and cost", blocks)


def data_section() -> Section:
    lines = "\n".join(f"- `{name}`: {what}" for name, what in DATA_FILES.items())
    return Section(
        "Data files", [Text(f"Beside this report, for pandas, rliable or a spreadsheet:\n{lines}")]
    )


def skipped_section(frame: pd.DataFrame) -> Section:
    runs = skipped(frame)
    block = Text("None.") if runs.empty else Table("Not counted, and why", frame_grid(runs))
    return Section("Runs not counted", [block])
