"""Helpers shared by test modules (fixtures live in conftest.py)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from lwail.cli import main
from lwail.data.demonstrations import transitions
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


SMALLER = {"td3.batch_size": 64, "hidden": (64, 64)}
"""Smaller learner batches and nets than the methods' own, to keep the smoke runs to seconds on a
shared 2-core machine (a scale never changes them). A method takes those its config has."""


def smoke_config(name: str, **fields: Any) -> Any:
    """Method `name`'s smoke-scale config on Hopper, with `SMALLER` and then `fields`: the config
    of the shared smoke runs (conftest.py's `smoke_run`) and of the tests that rerun them."""
    from lwail.experiments.registry import get_method

    method = get_method(name)
    own = {f.name for f in dataclasses.fields(method.config("smoke", task="hopper"))}
    smaller = {key: value for key, value in SMALLER.items() if key.partition(".")[0] in own}
    return method.config("smoke", task="hopper", **smaller, **fields)


def timeless_curve(out: Path) -> pd.DataFrame:
    """A run folder's curve without its wall-clock column: what two runs of one seed share."""
    return pd.read_csv(out / "curve.csv").drop(columns="wall_time_s")
