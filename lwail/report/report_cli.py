"""`lwail report [--suite NAME] [--results DIR] [--out DIR] [--context DIR]`."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def cmd_report(args: argparse.Namespace) -> int:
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


def register(commands: Any) -> None:
    """Add `report` to the `lwail` subcommands."""
    from lwail.paths import PROJECT_ROOT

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
        default=str(PROJECT_ROOT / "results"),
        help="the run folders (default: results/)",
    )
    parser.add_argument(
        "--out",
        default=str(PROJECT_ROOT / "report" / "out"),
        help="where the report goes (default: report/out/)",
    )
    parser.add_argument(
        "--context",
        help="a results folder whose longer runs of the same methods and tasks are drawn "
        "behind the curves of the runs' own grids (`lwail demo`: results/quick)",
    )
    parser.set_defaults(func=cmd_report)
