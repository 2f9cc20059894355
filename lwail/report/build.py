"""`build_report`: run folders -> the tidy frame (`frame`) -> the paper's cells (`cells`) ->
the tables and verdicts (`tables`, `verdicts`) -> the document's sections (`sections`) ->
REPORT.md, REPORT.pdf (`document`, `typeset`), figures/ and the scores as CSV (`export`).

Everything is read from the frame `load_results` returns; nothing opens a run file but it and
the heat map's heatmap.npz or critic.pt (`lwail.report.heatmap`). Beside the run folders, only
the paper's numbers (`lwail/report/paper/`) and bench/results/random-data-stats.md (our random
data beside Table 2: `lwail.report.appendix`) are read.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib
import pandas as pd

from lwail.errors import choose
from lwail.report import sections as make
from lwail.report.abstract import front_page
from lwail.report.cells import FIGURES, cell_matches, one_per_seed, with_settings
from lwail.report.context import Context, load_context
from lwail.report.document import Document, Section, Text, write_figures, write_markdown
from lwail.report.export import write_data
from lwail.report.frame import NO_SUITE, counted, final_scores, load_results, skipped
from lwail.report.paper import PaperTable, paper_tables
from lwail.report.tables import TableView, cells_frame, table_views
from lwail.report.typeset import write_pdf
from lwail.report.verdicts import quoted_numbers, verdicts

DEFAULT_RESULTS = Path("results")
DEFAULT_OUT = Path("report/out")
TITLE = "LWAIL reproduction report"
RC = {"pdf.fonttype": 42, "ps.fonttype": 42, "font.size": 7, "axes.titlesize": 8}
"""TrueType fonts in PDFs, so that their text can be searched and extracted."""


@dataclass(frozen=True)
class Built:
    """What `build_report` wrote."""

    markdown: Path
    pdf: Path
    figures: list[Path]
    data: list[Path]
    counted: int
    skipped: int


def build_report(
    results: Path, out: Path, suite: str | None = None, context: Path | None = None
) -> Built:
    """Read `results`, write out/REPORT.md, out/REPORT.pdf, out/figures/*.png|pdf and the
    scores as CSV (`lwail.report.export`). `suite`: a paper table or figure (table4 ... table10,
    figure8, figure9) shows only it, from every run; another suite the runs name keeps only
    its runs. `context`: a results folder whose longer runs of the same methods and tasks are
    drawn behind the curves of the runs' own grids (`lwail.report.context`)."""
    results, out = Path(results), Path(out)
    paper = paper_tables()
    frame = load_results(results)
    context_runs = load_context(Path(context)) if context is not None else None
    shown = [*paper, *FIGURES]
    if suite is not None:
        named = sorted(set(frame["suite"].dropna()) - set(shown) - {NO_SUITE})
        choose("suite", suite, [*shown, *named])
        if suite in shown:
            shown = [suite]
        else:
            frame = frame[(frame["suite"] == suite) | frame["suite"].isna()]
    scores = with_settings(final_scores(frame))
    matches = cell_matches(scores)
    filled = one_per_seed(matches)
    views = table_views(filled, [paper[name] for name in paper if name in shown])
    with matplotlib.rc_context(RC):
        document = assemble(
            frame, scores, matches, filled, views, paper, shown, results, context_runs
        )
        figures = write_figures(document, out)
        write_markdown(document, out / "REPORT.md")
        pdf = write_pdf(document, out)
    cells = [cells_frame(v.cells, v.spec.suite, v.budget) for v in views]
    data = write_data(frame, scores, cells, out)
    return Built(
        out / "REPORT.md", pdf, figures, data, counted(frame)["run"].nunique(), len(skipped(frame))
    )


def assemble(
    frame: pd.DataFrame,
    scores: pd.DataFrame,
    matches: pd.DataFrame,
    filled: pd.DataFrame,
    views: list[TableView],
    paper: dict[str, PaperTable],
    shown: list[str],
    results: Path,
    context: Context | None = None,
) -> Document:
    """The title page and the sections of the paper tables and figures in `shown`; with more
    than one shown (no --suite of the paper's), the heat map and the runs' own grids too (with
    `context`'s longer runs behind them)."""
    found = [v for v in verdicts(filled, quoted_numbers(paper)) if v.claim.suite in shown]
    curves = make.evaluations(counted(frame), filled)
    experts = make.expert_scores(scores)
    sections = [
        make.verdicts_section(found),
        Section("How to read this report", [Text(make.HOW_TO_READ)]),
    ]
    if len(shown) > 1:
        sections.append(make.appendix_section(scores))
    for name in shown:
        if name in paper:
            mine = [v for v in views if v.spec.suite == name]
            claim = [v for v in found if v.claim.suite == name]
            sections.append(make.table_section(paper[name], mine, claim, curves, experts))
    if len(shown) > 1:
        sections.append(make.aggregate_section(curves, filled))
    if set(FIGURES) & set(shown):
        claims = [v for v in found if v.claim.suite in FIGURES]
        sections.append(make.pseudo_reward_section(curves, filled, claims, shown))
    if len(shown) > 1:
        sections.append(make.heatmap_section(scores, results))
        sections.append(make.other_grids_section(scores, frame, context))
    sections.append(make.provenance_section(scores, matches, filled))
    sections += [make.data_section(), make.skipped_section(frame)]
    front = front_page(frame, scores, filled, views, found, results)
    return Document(TITLE, front, sections)
