"""Helpers shared by test modules (fixtures live in conftest.py)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from lwail.cli import main
from lwail.data.demos import transitions
from lwail.data.store import Episode


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """`lwail ARGS` in-process: (exit status, stdout, stderr); argparse's exits included."""
    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse's own errors
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def d4rl_arrays(episodes: Sequence[Episode]) -> dict[str, np.ndarray]:
    """Episodes as the flat arrays of a D4RL-style .npz/.hdf5 file (what `lwail data import`
    reads)."""
    data = transitions(episodes)
    return {
        "observations": data.observations,
        "next_observations": data.next_observations,
        "actions": data.actions,
        "rewards": np.concatenate([ep.rewards for ep in episodes]),
        "terminals": data.terminals,
        "timeouts": data.trajectory_ends & ~data.terminals,
    }
