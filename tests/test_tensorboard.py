"""TensorBoard events in every run folder: a smoke run's evaluations and losses as its CSVs hold
them, and a resumed run's steps each once, the interrupted run's steps after its checkpoint
hidden."""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from lwail.checkpoint import load_checkpoint, save_checkpoint
from lwail.experiments.registry import get_method
from lwail.methods import run_method
from lwail.runs import Run


def scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar series of the folder's event files, as TensorBoard reads them."""
    events = EventAccumulator(str(folder))
    events.Reload()
    return {
        tag: [(event.step, event.value) for event in events.Scalars(tag)]
        for tag in events.Tags()["scalars"]
    }


def test_a_smoke_run_writes_its_curve_and_losses_as_events(tmp_path):
    method = get_method("td3")
    config = method.config("smoke", task="hopper", total_steps=1000, eval_every=500)
    out = run_method(method, config, tmp_path / "run", progress=False)
    found = scalars(out)
    curve = pd.read_csv(out / "curve.csv")
    steps, scores = zip(*found["eval/normalized_score"], strict=True)
    assert list(steps) == curve["step"].tolist() == [0, 500, 1000]
    assert scores == pytest.approx(curve["normalized_score"].tolist(), rel=1e-6)
    train = pd.read_csv(out / "train.csv")
    losses = [key for key in train.columns if key.startswith("td3/")]
    assert losses and all(key in found for key in losses)
    for key in losses:
        assert [value for _, value in found[key]] == pytest.approx(train[key].tolist(), rel=1e-6)


def test_a_resumed_run_shows_every_step_once(tmp_path):
    out = tmp_path / "run"
    first = Run(out, "stand-in", {"seed": 0})
    first.begin(resumable=True)
    first.log_eval({"step": 0, "normalized_score": 1.0})
    first.log_eval({"step": 100, "normalized_score": 2.0})
    save_checkpoint(first, 100, None, {})
    # after the checkpoint, lost with the process that is killed here (no finish, no close)
    first.log_train({"step": 150, "loss": -1.0})
    first.log_eval({"step": 200, "normalized_score": -1.0})
    first.lock.release()
    time.sleep(1)  # event files sort by their creation second, then by a per-process count

    second = Run(out, "stand-in", {"seed": 0})
    assert second.begin(resumable=True)
    load_checkpoint(second, None)
    second.log_train({"step": 150, "loss": 0.5})
    second.log_eval({"step": 200, "normalized_score": 3.0})
    second.log_eval({"step": 300, "normalized_score": 4.0})
    second.finish()

    assert len(list(out.glob("events.out.tfevents.*"))) == 2
    found = scalars(out)
    assert found["eval/normalized_score"] == [(0, 1.0), (100, 2.0), (200, 3.0), (300, 4.0)]
    assert found["loss"] == [(150, 0.5)]
