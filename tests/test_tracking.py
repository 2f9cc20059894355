"""A run's hyperparameters in TensorBoard's HPARAMS tab, `--track` to
Weights & Biases (an optional library: a stand-in module plays it here), and the line a resumed
run prints."""

from __future__ import annotations

import importlib.machinery
import json
import sys
import types
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from helpers import run_cli
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import metadata

import lwail.training.loop
from lwail.runs import HPARAM_METRICS, Run, Tracking, tracking


def logged_hparams(folder: Path) -> tuple[dict[str, Any], list[str]]:
    """The hyperparameters of the folder's events, as TensorBoard's HPARAMS tab reads them, and
    the metrics it shows beside them."""
    events = EventAccumulator(str(folder))
    events.Reload()
    content = events.PluginTagToContent(metadata.PLUGIN_NAME)
    start = metadata.parse_session_start_info_plugin_data(content[metadata.SESSION_START_INFO_TAG])
    experiment = metadata.parse_experiment_plugin_data(content[metadata.EXPERIMENT_TAG])
    values = {}
    for key, value in start.hparams.items():
        kind = value.WhichOneof("kind")
        values[key] = getattr(value, kind)
    return values, [info.name.tag for info in experiment.metric_infos]


def test_a_run_logs_its_flattened_config_as_hyperparameters_at_its_start(tmp_path):
    config = {"task": "hopper", "seed": 3, "critic": {"lr": 1e-4, "input_form": "concat"}}
    run = Run(
        tmp_path / "run", "stand-in", {**config, "num_trajectories": None}, labels={"row": "A"}
    )
    run.begin()
    values, metrics = logged_hparams(run.out)  # before any row: at the start
    assert values == {
        "method": "stand-in",
        "labels.row": "A",
        "task": "hopper",
        "seed": 3,
        "critic.lr": pytest.approx(1e-4),
        "critic.input_form": "concat",
        "num_trajectories": "null",
    }
    assert metrics == list(HPARAM_METRICS)
    run.finish()


class StandInWandb:
    """What lwail uses of the `wandb` module, recording each call."""

    def __init__(self) -> None:
        self.inits: list[dict[str, Any]] = []
        self.logged: list[tuple[dict[str, float], int]] = []
        self.exit_codes: list[int] = []

    def module(self) -> types.ModuleType:
        module = types.ModuleType("wandb")
        module.__spec__ = importlib.machinery.ModuleSpec("wandb", None)
        module.init = self.init  # type: ignore[attr-defined]
        return module

    def init(self, **kwargs: Any) -> types.SimpleNamespace:
        self.inits.append(kwargs)
        return types.SimpleNamespace(
            log=lambda data, step: self.logged.append((data, step)),
            finish=lambda exit_code: self.exit_codes.append(exit_code),
        )


@pytest.fixture
def wandb(monkeypatch: pytest.MonkeyPatch) -> StandInWandb:
    stand_in = StandInWandb()
    monkeypatch.setitem(sys.modules, "wandb", stand_in.module())
    return stand_in


def test_a_tracked_run_sends_its_config_and_rows_and_says_how_it_ended(tmp_path, wandb):
    with tracking(Tracking("proj", "offline")):
        run = Run(
            tmp_path / "run", "stand-in", {"task": "hopper", "seed": 0, "td3": {"tau": 0.005}}
        )
        run.begin()
    run.log_train({"step": 100, "td3/critic_loss": 0.5})
    run.log_eval({"step": 100, "return": 7.0, "normalized_score": 1.5})
    run.finish()
    (init,) = wandb.inits
    assert init["project"] == "proj" and init["mode"] == "offline"
    assert init["dir"] == str(run.out) and init["name"] == "stand-in hopper seed0"
    assert init["config"] == {"method": "stand-in", "task": "hopper", "seed": 0, "td3.tau": 0.005}
    assert wandb.logged == [
        ({"td3/critic_loss": 0.5}, 100),
        ({"eval/return": 7.0, "eval/normalized_score": 1.5}, 100),
    ]
    assert wandb.exit_codes == [0]

    failing = Run(tmp_path / "failing", "stand-in", {"seed": 0})
    with tracking(Tracking("proj", "offline")):
        failing.begin()
    failing.fail("diverged")
    assert wandb.exit_codes == [0, 1]


def test_track_sends_a_cli_run_offline_by_default(capsys, tmp_path, hopper_expert, wandb):
    out = tmp_path / "run"
    code, _, err = run_cli(
        capsys, "train", "td3", "--scale", "smoke", "--steps", "600", "--out", str(out), "--track"
    )
    assert code == 0, err
    (init,) = wandb.inits
    assert (init["project"], init["mode"]) == ("lwail", "offline")
    assert init["config"]["method"] == "td3" and init["config"]["total_steps"] == 600
    scores = [step for data, step in wandb.logged if "eval/normalized_score" in data]
    assert scores == pd.read_csv(out / "curve.csv")["step"].tolist()
    assert wandb.exit_codes == [0]


def test_track_without_wandb_is_one_line_and_writes_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "wandb", None)  # what `import wandb` finds uninstalled
    out = tmp_path / "run"
    code, _, err = run_cli(capsys, "train", "td3", "--scale", "smoke", "--out", str(out), "--track")
    assert code == 2 and not out.exists()
    assert err.splitlines() == [
        "lwail: error: --track needs Weights & Biases, not installed here: "
        "pip install 'wandb>=0.19.10' (lwail runs without it)"
    ]


def test_a_resumed_run_says_from_which_step_in_one_line(
    capsys, tmp_path, hopper_expert, monkeypatch
):
    out = tmp_path / "run"
    args = ["train", "td3", "--scale", "smoke", "--steps", "1000", "--set", "eval_every=500"]
    save = lwail.training.loop.save_checkpoint

    def save_then_stop(run, step, stats_log, parts):
        save(run, step, stats_log, parts)
        if step == 500:
            raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(lwail.training.loop, "save_checkpoint", save_then_stop)
        with pytest.raises(KeyboardInterrupt):
            run_cli(capsys, *args, "--out", str(out))
    capsys.readouterr()
    code, stdout, err = run_cli(capsys, *args, "--out", str(out))
    assert code == 0, err
    lines = [line for line in stdout.splitlines() if line.startswith("resum")]
    assert lines == [f"resuming from step 500 ({out / 'checkpoint.pt'})"]
    assert json.loads((out / "status.json").read_text())["resumed_at_steps"] == [500]
