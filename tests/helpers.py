"""Helpers shared by test modules (fixtures live in conftest.py)."""

from __future__ import annotations

import pytest

from lwail.cli import main


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """`lwail ARGS` in-process: (exit status, stdout, stderr); argparse's exits included."""
    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse's own errors
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err
