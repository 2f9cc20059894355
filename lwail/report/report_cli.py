"""`lwail report [--suite NAME] [--results DIR] [--out DIR] [--context DIR]`, and
`lwail report --fill FILE ...` (the generated tables of Markdown documents)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def cmd_report(args: argparse.Namespace) -> int:
    if args.fill:
        return cmd_fill(args.fill)
    from lwail.io import check_writable_folder

    check_writable_folder(args.out, "report folder (--out)")  # before the runs are read
    from lwail.report.build import build_report

    start = time.perf_counter()
    context = Path(args.context) if args.context else None
    built = build_report(Path(args.results), Path(args.out), args.suite, context)
    print(
        f"report written: {built.markdown}, {built.pdf}, {len(built.figures)} figure files and "
        f"{', '.join(p.name for p in built.data)} ({built.counted} runs counted, "
        f"{built.skipped} skipped) in {time.perf_counter() - start:.1f} s"
    )
    return 0


def cmd_fill(paths: list[str]) -> int:
    from lwail.report.fill import fill

    for path in paths:
        count = fill(Path(path))
        print(f"{path}: {count} generated table{'' if count == 1 else 's'} written from its runs")
    return 0


def register(commands: Any) -> None:
    """Add `report` to the `lwail` subcommands."""
    from lwail.parsing import path_text

    parser = commands.add_parser(
        "report", help="tables and figures from the run folders: REPORT.md and REPORT.pdf"
    )
    parser.add_argument(
        "--suite",
        help="table4 ... table10, figure8, figure9: that table or figure alone, from every run; "
        "another suite the runs name: only its runs",
    )
    parser.add_argument(
        "--results",
        type=path_text,
        default="results",
        help="the run folders (default: results/)",
    )
    parser.add_argument(
        "--out",
        type=path_text,
        default="report/out",
        help="where the report goes (default: report/out/)",
    )
    parser.add_argument(
        "--context",
        type=path_text,
        help="a results folder whose longer runs of the same methods and tasks are drawn "
        "behind the curves of the runs' own grids (`lwail demo`: results/quick)",
    )
    parser.add_argument(
        "--fill",
        nargs="+",
        metavar="FILE",
        help="instead of a report: rewrite the generated tables of these Markdown files (between "
        "`<!-- lwail table KIND ... -->` and `<!-- end lwail table -->`) from the runs they "
        "name (lwail/report/fill.py; default: none, the report is built)",
    )
    parser.set_defaults(func=cmd_report)
