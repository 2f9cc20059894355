"""`build_report`: run folders -> the tidy frame -> sections -> REPORT.md, REPORT.pdf, figures.

Everything is read from the frame `load_results` returns; nothing here opens a run file except
the optional critic.pt of the heat map (`lwail.report.heatmap`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import pandas as pd

from lwail.errors import choose
from lwail.paths import PROJECT_ROOT
from lwail.report.document import (
    Plot,
    Section,
    Table,
    Text,
    write_figures,
    write_markdown,
    write_pdf,
)
from lwail.report.figures import learning_curves, pseudo_reward_figure, reward_heatmap
from lwail.report.frame import FINAL_EVALS, counted, final_scores, load_results, skipped
from lwail.report.heatmap import CRITIC_FILE, MAZES, critic_reward
from lwail.report.paper import PaperTable, paper_tables
from lwail.report.tables import (
    BOOTSTRAP_REPS,
    CONFIDENCE,
    TableSpec,
    cells,
    cells_grid,
    frame_grid,
    iqm_grid,
    iqm_table,
    narrowed,
    table_specs,
)

if TYPE_CHECKING:
    from lwail.maze2d import Layout

DEFAULT_RESULTS = PROJECT_ROOT / "results"
DEFAULT_OUT = PROJECT_ROOT / "report" / "out"
TITLE = "LWAIL reproduction report"
MUJOCO = ("hopper", "halfcheetah", "walker2d", "ant")
SCALE_ORDER = ("paper", "quick", "demo", "smoke")
RC = {"pdf.fonttype": 42, "ps.fonttype": 42, "font.size": 8, "axes.titlesize": 9}
"""TrueType fonts in PDFs, so that their text can be searched and extracted."""

HOW_TO_READ = f"""\
How to read a table cell (ours beside the paper's):
- line 1, ours: mean ± std of the final normalized score over seeds. A run's final score is the \
mean D4RL-normalized score of its last {FINAL_EVALS} evaluation(s) (each the mean over the \
evaluation episodes); std is the sample standard deviation (ddof=1), shown from 2 seeds on.
- line 2: the number of seeds (complete runs) and the scale they ran at (paper: 1M env steps; \
quick: 200k; demo: 30k; smoke: a code-path check that learns nothing).
- line 3: the paper's value (appendix Tables 4-10, report/paper/tableN.csv); line 4: Δ = ours - \
paper.
- {chr(8212)}: no complete run yet (never a zero). average: the mean of the row's task-column \
means, as the paper's Average, only when every task cell has a run.
- IQM: the interquartile mean of all of a row's runs' final scores across its tasks, with a \
{CONFIDENCE:.0%} percentile interval from a stratified bootstrap ({BOOTSTRAP_REPS} resamples of \
the runs within each task), rliable's method; computed with numpy and scipy because \
rliable.library does not import beside pandas 3 (its arch dependency fails).
- Only runs whose status.json says complete count; the others are listed, with the reason, at \
the end. Learning curves: normalized score vs env step, mean and a ± std band over seeds."""


@dataclass(frozen=True)
class Built:
    """What `build_report` wrote."""

    markdown: Path
    pdf: Path
    figures: list[Path]
    counted: int
    skipped: int


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()


def scales(frame: pd.DataFrame) -> list[str]:
    """The scales in `frame`, largest budget first."""
    present = set(frame["scale"].dropna())
    return [s for s in SCALE_ORDER if s in present] + sorted(present - set(SCALE_ORDER))


def select_suite(
    frame: pd.DataFrame, suite: str | None, paper: dict[str, PaperTable]
) -> pd.DataFrame:
    """The frame's runs of `suite` (and those whose config could not say), or all."""
    if suite is None:
        return frame
    known = frame["suite"].dropna()
    choose("suite", suite, [*paper, *sorted(set(known) - set(paper))])
    return frame[(frame["suite"] == suite) | frame["suite"].isna()]


def build_report(results: Path, out: Path, suite: str | None = None) -> Built:
    """Read `results`, write out/REPORT.md, out/REPORT.pdf and out/figures/*.png|pdf."""
    paper = paper_tables()
    frame = select_suite(load_results(results), suite, paper)
    with matplotlib.rc_context(RC):
        sections = assemble(frame, paper, Path(results), suite)
        figures = write_figures(sections, out)
        write_markdown(TITLE, sections, out / "REPORT.md")
        write_pdf(TITLE, sections, out / "REPORT.pdf")
    return Built(
        out / "REPORT.md",
        out / "REPORT.pdf",
        figures,
        counted(frame)["run"].nunique(),
        len(skipped(frame)),
    )


def assemble(
    frame: pd.DataFrame, paper: dict[str, PaperTable], results: Path, suite: str | None
) -> list[Section]:
    scores = final_scores(frame)
    runs = counted(frame)
    iqm = iqm_table(scores)
    specs = [s for s in table_specs(scores, paper) if suite is None or s.suite == suite]
    return [
        overview(frame, scores, results),
        *(suite_section(spec, scores, runs, iqm) for spec in specs),
        pseudo_reward_section(runs),
        heatmap_section(scores, results),
        Section("Runs counted", [runs_block(scores)]),
        Section("Runs skipped", [skipped_block(frame)]),
    ]


def overview(frame: pd.DataFrame, scores: pd.DataFrame, results: Path) -> Section:
    found = frame["run"].nunique()
    if results.resolve().is_relative_to(PROJECT_ROOT):  # no local path in a committed report
        results = results.resolve().relative_to(PROJECT_ROOT)
    summary = (
        f"Made by `lwail report` from `{results}`: {found} run folders, {len(scores)} counted, "
        f"{found - len(scores)} skipped (listed at the end)."
    )
    return Section("Overview", [Text(summary), Text(HOW_TO_READ)])


def suite_section(
    spec: TableSpec, scores: pd.DataFrame, runs: pd.DataFrame, iqm: pd.DataFrame
) -> Section:
    """The suite's table at each scale it ran at (the paper's values alone before any run),
    its IQM per row and its learning curves."""
    section = Section(spec.title)
    mine = scores[scores["suite"] == spec.suite]
    for scale in scales(mine) or [None]:
        at = mine[mine["scale"] == scale]
        label = f"ours at scale {scale}" if scale else "no complete runs yet"
        shown = narrowed(spec, at)
        grid = cells_grid(cells(at, shown), shown, scale)
        section.blocks.append(Table(f"{spec.title} ({label})", grid))
        if scale is None:
            continue
        rows = iqm[(iqm["suite"] == spec.suite) & (iqm["scale"] == scale)]
        section.blocks.append(Table(f"IQM over tasks, scale {scale}", iqm_grid(rows, shown.rows)))
        curves = runs[(runs["suite"] == spec.suite) & (runs["scale"] == scale)]
        title = f"{spec.title}: learning curves, scale {scale}"
        figure = learning_curves(curves, shown.rows, shown.columns, title, spec.paper)
        section.blocks.append(Plot(slug(f"{spec.suite}-{scale}-curves"), title, figure))
    return section


def standard_lwail(runs: pd.DataFrame) -> pd.DataFrame:
    """LWAIL as the appendix's Figures 8-9 run it: ICVF encoder, the default expert data (not
    Table 9's mismatched one), 1 trajectory, no subsampling, MuJoCo tasks."""
    return _one_expert_trajectory(runs[(runs["method"] == "lwail") & (runs["encoder"] != "none")])


def without_icvf(runs: pd.DataFrame) -> pd.DataFrame:
    """LWAIL on raw states: method lwail-noemb, or lwail with encoder none."""
    raw = (runs["method"] == "lwail-noemb") | (
        (runs["method"] == "lwail") & (runs["encoder"] == "none")
    )
    return _one_expert_trajectory(runs[raw])


def _one_expert_trajectory(runs: pd.DataFrame) -> pd.DataFrame:
    keep = (runs["num_trajectories"] == 1) & (runs["subsample"] == 1)
    keep &= runs["expert_dataset"].isna() & runs["task"].isin(MUJOCO)
    return one_run_per_seed(runs[keep])


def one_run_per_seed(runs: pd.DataFrame) -> pd.DataFrame:
    """The same setting run in several suites counts once per (task, scale, seed): the first
    folder."""
    first = runs.groupby(["task", "scale", "seed"])["run"].min()
    return runs[runs["run"].isin(first)]


def pseudo_reward_section(runs: pd.DataFrame) -> Section:
    """Figures 8 (with and without the sigmoid) and 9 (with and without ICVF), per scale."""
    section = Section("Pseudo-reward against the true reward (Figures 8 and 9)")
    with_icvf, raw = standard_lwail(runs), without_icvf(runs)
    for scale in scales(with_icvf):
        ours = with_icvf[with_icvf["scale"] == scale]
        logged = set(ours[ours["pseudo_reward_raw"].notna()]["column"])
        columns = [c for c in MUJOCO if c in logged]
        if columns:
            variants = [
                ("with sigmoid", ours, "pseudo_reward"),
                ("without sigmoid", ours, "pseudo_reward_raw"),
            ]
            title = f"Figure 8: pseudo-reward with and without the sigmoid, scale {scale}"
            figure = pseudo_reward_figure(variants, columns, title)
            section.blocks.append(Plot(slug(f"figure8-{scale}"), title, figure))
        theirs = raw[raw["scale"] == scale]
        both = [c for c in MUJOCO if {c} <= set(ours["column"]) & set(theirs["column"])]
        if both:
            variants = [("ICVF", ours, "pseudo_reward"), ("no ICVF", theirs, "pseudo_reward")]
            title = f"Figure 9: pseudo-reward with and without ICVF, scale {scale}"
            figure = pseudo_reward_figure(variants, both, title)
            section.blocks.append(Plot(slug(f"figure9-{scale}"), title, figure))
    if not section.blocks:
        section.blocks.append(
            Text(
                "Not drawn yet: no complete LWAIL run (ICVF encoder, the default expert data, 1 "
                "trajectory, no subsampling) on a MuJoCo task logs its pseudo-reward."
            )
        )
    return section


def heatmap_section(scores: pd.DataFrame, results: Path) -> Section:
    """Section 4.1's heat map for each counted maze2d run that saved its critic."""
    section = Section("Maze2d reward heat map (section 4.1)")
    section.blocks.append(
        Text(
            f"Drawn for each counted maze2d run whose folder holds `{CRITIC_FILE}` (the "
            "state dict of its final `lwail.critic.Critic`; the encoder comes from the run's "
            "config `encoder_path`, else `encoder`): sigmoid(-f(phi(s), phi(s'))) with "
            "s = s' = (x, y, 0, 0) over the maze, walls in black."
        )
    )
    mazes = scores[scores["task"].isin(list(MAZES))]
    saved = [r for r in mazes.itertuples() if (results / r.run / CRITIC_FILE).is_file()]
    for run in saved:
        title = f"Pseudo-reward over {run.task}, {run.run}"
        try:
            figure = reward_heatmap(critic_reward(results / run.run), _layout(run.task), title)
        except Exception as exc:  # any unreadable critic.pt: report it, keep going
            section.blocks.append(Text(f"`{run.run}`: not drawn: {type(exc).__name__}: {exc}"))
            continue
        section.blocks.append(Plot(slug(f"heatmap-{run.run}"), title, figure))
    if not saved:
        section.blocks.append(Text(f"Not drawn yet: no counted maze2d run holds {CRITIC_FILE}."))
    return section


def _layout(task: str) -> Layout:
    """The maze of a maze2d task (imported on use: lwail.maze2d loads gymnasium-robotics)."""
    from lwail.maze2d import layout

    return layout(MAZES[task])


def runs_block(scores: pd.DataFrame) -> Table | Text:
    if scores.empty:
        return Text("None yet.")
    columns = ["run", "suite", "row", "method", "task", "seed", "scale", "final_step", "final"]
    listed = scores[columns].astype({"final_step": "Int64"})
    title = "final: the mean normalized score of the last evaluation(s)"
    return Table(title, frame_grid(listed))


def skipped_block(frame: pd.DataFrame) -> Table | Text:
    runs = skipped(frame)
    return Text("None.") if runs.empty else Table("Not counted", frame_grid(runs))
