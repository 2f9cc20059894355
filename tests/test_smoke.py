"""Every method the registry lists, a user's plugins and new ones included, trains a smoke-scale
run on real Hopper into a complete run folder. What only one method's run writes is checked in
that method's own test module, on the same run (conftest.py's `smoke_run`)."""

from __future__ import annotations

import json
from itertools import pairwise

import numpy as np
import pandas as pd
import pytest
from helpers import smoke_config

from lwail.experiments.registry import all_methods
from lwail.tasks import get_task

CURVE_COLUMNS = {
    "step",
    "return",
    "return_std",
    "normalized_score",
    "normalized_score_std",
    "episode_length",
    "true_reward_per_step",
    "action_square_per_step",
}
BUDGET_IN_BATCHES = {"bc"}
"""Methods whose curve counts gradient batches, not env steps; their budget is checked in their
own module (tests/test_imitation_methods.py: bc's is imitation's epochs)."""
TRUE_REWARD = {"td3", "td3-sigmoid"}
"""Methods that learn from the task's reward and so load no demonstrations."""


@pytest.mark.parametrize("name", all_methods())
def test_smoke_run_writes_a_complete_curve(smoke_run, name):
    out = smoke_run(name)
    config = smoke_config(name)
    curve = pd.read_csv(out / "curve.csv")
    assert set(curve.columns) >= CURVE_COLUMNS
    assert np.isfinite(curve[sorted(CURVE_COLUMNS)].to_numpy()).all()
    steps = curve["step"].tolist()
    evaluations = config.total_steps // config.eval_every
    if name in BUDGET_IN_BATCHES:
        assert len(steps) == evaluations + 1 and steps[0] == 0
        assert all(a < b for a, b in pairwise(steps))
    else:
        assert steps == [k * config.eval_every for k in range(evaluations + 1)]
        assert steps[-1] == config.total_steps
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "complete" and status["steps"] == steps[-1]
    saved = json.loads((out / "config.json").read_text())
    assert saved["method"] == name
    assert saved["config"]["scale"] == "smoke" and saved["config"]["task"] == "hopper"
    if name not in TRUE_REWARD:  # the demonstrations it imitated and their score, its ceiling
        assert saved["config"]["expert_dataset_id"] == "lwail/hopper/expert-v0"
        expert = get_task("hopper").normalized_score(saved["config"]["expert_return"])
        assert saved["config"]["expert_score"] == pytest.approx(expert)
    train = pd.read_csv(out / "train.csv")
    assert len(train) and train["step"].between(1, steps[-1]).all()
