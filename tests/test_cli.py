"""The `lwail` command as a user runs it: listings, bad input, a smoke run, the expert path."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import torch
from helpers import run_cli


def test_envs_lists_every_task(capsys):
    code, out, _ = run_cli(capsys, "envs")
    assert code == 0
    for name in ["hopper", "halfcheetah", "walker2d", "ant", "halfcheetah-mismatch",
                 "maze2d-umaze", "maze2d-medium", "maze2d-large"]:  # fmt: skip
        assert name in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "nope"], "unknown method 'nope'; valid: "),
        (["train", "lwail", "--task", "nope"], "unknown task 'nope'; valid: hopper"),
        (["train", "lwail", "--steps", "-5"], "expected a positive integer, got -5"),
        (["train", "lwail", "--steps", "0"], "expected a positive integer, got 0"),
        (["train", "lwail", "--seed", "x"], "expected a seed >= 0"),
        (["train", "lwail", "--scale", "huge"], "unknown scale 'huge'; valid: paper, quick"),
        (["train", "lwail", "--set", "critic.nope=1"], "unknown config field 'critic.nope'"),
        (["train", "lwail", "--set", "critic.input_form=sum"], "not one of concat, difference"),
        (["train", "lwail", "--set", "eval_episodes=0"], "eval_episodes must be a positive"),
        (["train", "lwail", "--set", "compile=fast"], "'fast' is not one of auto, on, off"),
        (
            ["train", "lwail", "--set", "matmul_precision=low"],
            "'low' is not one of highest, high, medium",
        ),
        (["train", "td3", "--encoder", "none"], "takes no --encoder"),
        (["train", "lwail", "--encoder", "/no/such.pt"], "does not exist"),
        (["train", "lwail", "--expert-dataset", "lwail/hopper/nope-v0"], "unknown dataset"),
        (["data", "random", "nope"], "unknown task 'nope'"),
        (["expert", "train", "hopper", "--out", "x.zip"], "--out must end in .pt"),
    ],
)
def test_bad_input_is_one_line_a_nonzero_exit_and_nothing_written(
    capsys, tmp_path, monkeypatch, args, message
):
    monkeypatch.chdir(tmp_path)
    out_dir = tmp_path / "run"
    extra = ["--out", str(out_dir)] if args[0] == "train" else []
    code, _, err = run_cli(capsys, *args, *extra)
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not out_dir.exists()


def test_train_smoke_from_the_command_line_and_refuse_to_overwrite(capsys, tmp_path, hopper_expert):
    out = tmp_path / "td3"
    code, stdout, _ = run_cli(
        capsys, "train", "td3", "--scale", "smoke", "--steps", "600", "--out", str(out)
    )
    assert code == 0 and "run complete" in stdout
    assert json.loads((out / "status.json").read_text())["status"] == "complete"
    assert (out / "curve.csv").read_text().splitlines()[0].startswith("step,return")
    code, _, err = run_cli(capsys, "train", "td3", "--scale", "smoke", "--out", str(out))
    assert code == 2 and "already holds a complete run" in err


def test_expert_train_saves_a_policy_that_records_a_dataset(capsys, tmp_path):
    policy = tmp_path / "hopper-td3.pt"
    code, _, _ = run_cli(
        capsys, "expert", "train", "hopper", "--scale", "smoke", "--steps", "600",
        "--out", str(policy),
    )  # fmt: skip
    assert code == 0 and policy.is_file()
    # The file holds the actor of the best evaluation, which replays to that evaluation's return.
    from lwail.evaluation import evaluate
    from lwail.tasks import get_task
    from lwail.td3 import load_actor

    actor, meta = load_actor(policy)
    curve = pd.read_csv(Path(meta["run"]) / "curve.csv")
    best = curve.loc[curve["return"].idxmax()]
    assert (meta["best_step"], meta["best_return"]) == (best["step"], best["return"])
    task = get_task("hopper")

    def act(obs):
        with torch.no_grad():
            return actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    replay = evaluate(act, task.make_env(), task, episodes=2, seed=100)
    assert replay["return"] == pytest.approx(meta["best_return"], rel=1e-5)
    code, _, err = run_cli(
        capsys, "data", "expert", "hopper", "--policy", str(policy), "--episodes", "2",
        "--id", "lwail/hopper/td3-smoke-v0",
    )  # fmt: skip
    assert code == 0, err
    from lwail.data.store import dataset_metadata

    meta = dataset_metadata("lwail/hopper/td3-smoke-v0")["lwail"]
    assert meta["episodes"] == 2 and "lwail-td3" in meta["algorithm"]
