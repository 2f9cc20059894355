"""Nothing lost, nothing trusted that was not named: a run folder is replaced only under
`--force` (also where its status cannot be read, or where two writers start together), a
checkpoint resumes only the run it is of, a pickle beside a policy loads only when named, and
`lwail data verify` fails on a dataset whose metadata is broken."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import run_cli

import lwail.training.loop
from lwail.checkpoint import CHECKPOINT, load_checkpoint, save_checkpoint
from lwail.data.store import make_episode, save_dataset
from lwail.errors import UserError
from lwail.runs import Run, read_status
from lwail.tasks import get_task

REPO = Path(__file__).resolve().parents[1]

HOPPER = get_task("hopper")


def one_line(err: str) -> str:
    """The error line of a command's stderr, checked to be its only line and no traceback."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def files(folder: Path) -> dict[str, bytes]:
    """Every file of a folder, by name, with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def td3_command(out: Path, *extra: str) -> list[str]:
    """TD3 at smoke scale, 600 steps, one thread, a smaller batch (seconds per run)."""
    return [
        "train", "td3", "--scale", "smoke", "--steps", "600", "--threads", "1",
        "--set", "td3.batch_size=64", "--out", str(out), *extra,
    ]  # fmt: skip


def stand_in_run(out: Path, method: str = "stand-in", seed: int = 0) -> Run:
    """A begun run of `method` with one evaluation, at step 100, and its checkpoint."""
    run = Run(out, method, {"seed": seed})
    run.begin(resumable=True)
    run.log_eval({"step": 100, "normalized_score": 1.0})
    save_checkpoint(run, 100, None, {})
    return run


# --- a run folder is replaced only under --force --------------------------------------------

UNREADABLE = {"missing": None, "empty": "", "garbage": "{not json", "not a status": "[1, 2]"}


@pytest.mark.parametrize("status", UNREADABLE.values(), ids=UNREADABLE.keys())
def test_run_files_with_an_unreadable_status_are_refused_never_wiped(tmp_path, status):
    out = tmp_path / "run"
    run = stand_in_run(out)
    run.finish()
    if status is None:
        (out / "status.json").unlink()
    else:
        (out / "status.json").write_text(status)
    before = files(out)
    with pytest.raises(UserError, match=r"status\.json is missing or unreadable; pass --force"):
        Run(out, "stand-in", {"seed": 0})
    assert files(out) == before

    forced = Run(out, "stand-in", {"seed": 0}, force=True)
    forced.begin()
    forced.log_eval({"step": 100, "normalized_score": 2.0})
    forced.finish()
    assert read_status(out)["status"] == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_the_cli_refuses_a_complete_run_whose_status_is_garbage(capsys, tmp_path, hopper_expert):
    out = tmp_path / "td3"
    code, _, err = run_cli(capsys, *td3_command(out))
    assert code == 0, err
    (out / "status.json").write_text("garbage")
    before = files(out)
    code, _, err = run_cli(capsys, *td3_command(out))
    assert code == 2 and "status.json is missing or unreadable" in one_line(err)
    assert files(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["td3"]


def test_a_run_completed_after_a_second_run_was_made_is_not_wiped_by_it(tmp_path):
    """The second writer checked the folder (free) before the first began: its `begin`, under
    the lock, finds the first run complete and is refused."""
    out = tmp_path / "run"
    first, second = Run(out, "stand-in", {"seed": 0}), Run(out, "stand-in", {"seed": 0})
    first.begin()
    first.log_eval({"step": 100, "normalized_score": 1.0})
    first.finish()
    before = files(out)
    with pytest.raises(UserError, match="already holds a complete run"):
        second.begin()
    assert files(out) == before
    assert second.lock.fd is None  # released: a later writer is not locked out


def start_cli(args: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "lwail.cli", *args],
        cwd=REPO,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.slow
def test_two_writers_started_together_cannot_both_pass(tmp_path, hopper_expert):
    out = tmp_path / "td3"
    writers = [start_cli(td3_command(out)) for _ in range(2)]
    ended = [(w.wait(timeout=600), w.stderr.read()) for w in writers]  # type: ignore[union-attr]
    assert sorted(code for code, _ in ended) == [0, 2], ended
    refused = next(err for code, err in ended if code == 2)
    error = [line for line in refused.splitlines() if line.startswith("lwail: error:")]
    assert "Traceback" not in refused and len(error) == 1, refused
    assert "is in use by pid" in error[0] or "already holds a complete run" in error[0]
    status = read_status(out)
    assert status is not None and status["status"] == "complete" and status["steps"] == 600
    assert (out / "curve.csv").read_text().splitlines()[-1].startswith("600,")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["td3"]


# --- a checkpoint resumes only its own run ---------------------------------------------------


@pytest.mark.parametrize(
    ("method", "seed", "message"),
    [
        ("lwail", 0, r"checkpoint of another run \(not td3\)"),
        ("td3", 1, r"checkpoint of another run \(another td3 config\)"),
    ],
)
def test_a_checkpoint_copied_from_another_run_is_refused(tmp_path, method, seed, message):
    stand_in_run(tmp_path / "theirs", method, seed).release()
    ours = tmp_path / "ours"
    stand_in_run(ours, "td3").release()
    shutil.copy(tmp_path / "theirs" / CHECKPOINT, ours / CHECKPOINT)
    before = files(ours)
    run = Run(ours, "td3", {"seed": 0})
    with pytest.raises(UserError, match=message):
        run.begin(resumable=True)
    assert files(ours) == before  # not even status.json rewritten
    assert run.lock.fd is None


def test_a_checkpoint_whose_step_was_edited_is_refused(tmp_path):
    out = tmp_path / "run"
    stand_in_run(out).release()
    state = torch.load(out / CHECKPOINT, weights_only=True)
    torch.save({**state, "step": 1000}, out / CHECKPOINT)
    before = files(out)
    run = Run(out, "stand-in", {"seed": 0})
    with pytest.raises(UserError, match="says step 1000 but its curve ends at step 100"):
        run.begin(resumable=True)
    assert files(out) == before


def test_a_checkpoint_of_this_run_resumes(tmp_path):
    out = tmp_path / "run"
    stand_in_run(out).release()
    run = Run(out, "stand-in", {"seed": 0})
    assert run.begin(resumable=True)
    assert load_checkpoint(run, None)["step"] == 100
    run.release()


def test_the_cli_refuses_a_td3_checkpoint_with_an_edited_step(
    capsys, tmp_path, monkeypatch, hopper_expert
):
    out = tmp_path / "td3"
    save = lwail.training.loop.save_checkpoint

    def save_then_stop(run, at, stats_log, parts):
        save(run, at, stats_log, parts)
        if at == 500:
            raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(lwail.training.loop, "save_checkpoint", save_then_stop)
        with pytest.raises(KeyboardInterrupt):
            run_cli(capsys, *td3_command(out))
    capsys.readouterr()  # the interrupted run's progress bar
    state = torch.load(out / CHECKPOINT, weights_only=True)
    torch.save({**state, "step": 100}, out / CHECKPOINT)
    before = files(out)
    code, _, err = run_cli(capsys, *td3_command(out))
    assert code == 2 and "says step 100 but its curve ends at step 500" in one_line(err)
    assert files(out) == before


# --- a pickle beside a policy loads only when named --------------------------------------------


class Payload:
    """A pickle that, when loaded, creates the file `marker`: code run by unpickling."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


@pytest.fixture(scope="module")
def sb3_zip(tmp_path_factory) -> Path:
    from stable_baselines3 import SAC

    model = SAC("MlpPolicy", HOPPER.make_env(), policy_kwargs={"net_arch": [16]}, device="cpu")
    path = tmp_path_factory.mktemp("policy") / "sac-hopper.zip"
    model.save(path)
    return path


def test_a_vecnormalize_pickle_beside_a_zip_is_not_loaded_unless_named(
    capsys, tmp_path, sb3_zip, monkeypatch
):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    policy = tmp_path / "sac-hopper.zip"
    shutil.copy(sb3_zip, policy)
    beside = tmp_path / "sac-hopper-vecnormalize.pkl"
    marker = tmp_path / "payload-ran"
    beside.write_bytes(pickle.dumps(Payload(marker)))
    expert = ["data", "expert", "hopper", "--policy", str(policy), "--episodes", "1"]

    code, _, err = run_cli(capsys, *expert)
    assert code == 2 and f"--vecnormalize {beside}" in one_line(err)
    assert not marker.exists() and not (tmp_path / "minari").exists()

    code, _, err = run_cli(capsys, *expert, "--vecnormalize", str(beside))  # named: trusted
    assert marker.exists()  # the payload's file, which is no VecNormalize
    assert code == 2 and f"VecNormalize statistics {beside} cannot be read" in one_line(err)


# --- a check that finds a broken dataset fails -----------------------------------------------


def make_dataset(dataset_id: str) -> Path:
    steps = 5
    last = np.arange(steps) == steps - 1
    episode = make_episode(
        np.zeros((steps + 1, HOPPER.obs_dim)),
        np.zeros((steps, HOPPER.act_dim)),
        np.zeros(steps),
        np.zeros(steps, bool),
        last,
    )
    return save_dataset(
        dataset_id, [episode], HOPPER, {"kind": "test"}, algorithm_name="t", description="t"
    )


BROKEN_METADATA = {
    "garbage": lambda meta: "{not json",
    "no checksums": lambda meta: json.dumps({**meta, "lwail": "junk"}),
}


@pytest.mark.parametrize("garble", BROKEN_METADATA.values(), ids=BROKEN_METADATA.keys())
def test_verify_fails_on_a_dataset_whose_metadata_is_broken(capsys, tmp_path, monkeypatch, garble):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    make_dataset("lwail/hopper/good-v0")
    metadata = make_dataset("lwail/hopper/broken-v0") / "data" / "metadata.json"
    metadata.write_text(garble(json.loads(metadata.read_text())))

    code, out, err = run_cli(capsys, "data", "verify")
    assert code == 2 and "1 of 2 datasets failed: lwail/hopper/broken-v0" in one_line(err)
    lines = out.splitlines()
    assert len(lines) == 2 and lines[1] == "lwail/hopper/good-v0: ok", out
    assert lines[0].startswith("dataset lwail/hopper/broken-v0"), out

    code, out, err = run_cli(capsys, "data", "verify", "lwail/hopper/broken-v0")
    assert code == 2 and "1 of 1 datasets failed" in one_line(err)
