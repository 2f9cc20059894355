"""Reliability of a run folder: mid-run checkpoints and resuming from them (the resumed files are
an uninterrupted run's, byte for byte but wall times; the PPO-based methods' keep every
evaluation and the rows before the checkpoint), one writer per folder, interrupted runs read as
such, and `--force` keeping the old run until the new one completes."""

from __future__ import annotations

import csv
import json
import os
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import run_cli

import baselines.imitation_methods
import baselines.iqlearn
import baselines.pwil
import lwail.trainer
from lwail.checkpoint import env_state, restore_env
from lwail.config import OffPolicyConfig, scaled
from lwail.errors import RunFailed, UserError
from lwail.lock import FolderLock
from lwail.methods import Method, get_method, run_method
from lwail.paths import PROJECT_ROOT
from lwail.report.frame import load_results, skipped
from lwail.rewards import EnvReward
from lwail.runs import CHECKPOINT, Run, read_status, run_state
from lwail.tasks import get_task

SMALL = {
    "td3.batch_size": 64,
    "hidden": (64, 64),
    "curl.batch_size": 32,
    "curl.hidden": (32, 32),
}
"""Smaller learners than the methods' own, so that each smoke run takes seconds (a scale never
changes them; fields a method lacks are skipped)."""


def rows(path: Path) -> list[dict[str, str]]:
    """A CSV's rows as its text has them, but the wall-time column."""
    with open(path, newline="") as handle:
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(handle)]


def same_files(a: Path, b: Path) -> None:
    for name in ("curve.csv", "train.csv"):
        assert rows(a / name) == rows(b / name), name
    with open(a / "curve.csv") as first, open(b / "curve.csv") as second:
        assert first.readline() == second.readline()  # the same columns, in the same order


def interrupt_after(monkeypatch: pytest.MonkeyPatch, module: object, step: int) -> None:
    """Ctrl-C right after the loop in `module` saved its checkpoint at `step`."""
    save = module.save_checkpoint  # type: ignore[attr-defined]

    def save_then_stop(run, at, stats_log, parts):
        save(run, at, stats_log, parts)
        if at == step:
            raise KeyboardInterrupt

    monkeypatch.setattr(module, "save_checkpoint", save_then_stop)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "module"),
    [
        ("lwail", lwail.trainer),  # the critic, its schedule and the cached rewards
        ("lwail-curl", lwail.trainer),  # an encoder trained online
        ("pwil-td3-states", lwail.trainer),  # a reward kept by an env wrapper
        ("pwil", baselines.pwil),  # its own SAC loop, expert rows in every batch
        ("iqlearn", baselines.iqlearn),  # its own loop
    ],
)
def test_an_interrupted_run_resumes_to_an_uninterrupted_runs_files(
    tmp_path, monkeypatch, hopper_expert, name, module
):
    method = get_method(name)
    config = method.config("smoke", task="hopper", seed=0, **SMALL)
    whole = run_method(method, config, tmp_path / "whole", progress=False)
    assert not (whole / CHECKPOINT).exists()  # a complete run keeps none

    with monkeypatch.context() as patch:
        interrupt_after(patch, module, 1000)
        with pytest.raises(KeyboardInterrupt):
            run_method(method, config, tmp_path / "cut", progress=False)
    cut = tmp_path / "cut"
    assert read_status(cut)["reason"] == "interrupted"
    state = torch.load(cut / CHECKPOINT, weights_only=True)  # tensors and containers only
    assert state["step"] == 1000 and [r["step"] for r in state["run"]["curve"]] == [0, 500, 1000]

    run_method(method, config, cut, progress=False)  # the same command again
    status = read_status(cut)
    assert status["status"] == "complete" and status["resumed_at_steps"] == [1000]
    same_files(whole, cut)
    assert not (cut / CHECKPOINT).exists()


def td3_command(out: Path, *extra: str) -> list[str]:
    """TD3 at smoke scale, one thread, a smaller batch (seconds per run)."""
    return [
        "train", "td3", "--scale", "smoke", "--threads", "1", "--set", "td3.batch_size=64",
        "--out", str(out), *extra,
    ]  # fmt: skip


def start_cli(args: list[str], log: Path) -> subprocess.Popen:
    """`lwail ARGS` in a process of its own, its output (the progress bar) into `log`."""
    with open(log, "w") as handle:
        return subprocess.Popen(
            [sys.executable, "-m", "lwail.cli", *args],
            cwd=PROJECT_ROOT,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
            stdout=handle,
            stderr=subprocess.STDOUT,
        )


def wait_for(condition, process: subprocess.Popen, what: str, timeout: float = 300) -> None:
    deadline = time.time() + timeout
    while not condition():
        if process.poll() is not None:
            raise AssertionError(f"the run ended ({process.returncode}) before {what}")
        if time.time() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def checkpoint_step(out: Path) -> int:
    try:
        return int(torch.load(out / CHECKPOINT, weights_only=True)["step"])
    except (OSError, RuntimeError, EOFError):
        return -1


@pytest.mark.slow
def test_a_killed_run_reads_interrupted_and_the_same_command_resumes_it(
    capsys, tmp_path, hopper_expert
):
    args = ["--steps", "2000"]
    code, _, err = run_cli(capsys, *td3_command(tmp_path / "whole", *args))
    assert code == 0, err
    out = tmp_path / "td3"
    process = start_cli(td3_command(out, *args), tmp_path / "killed.log")
    try:
        wait_for(lambda: checkpoint_step(out) >= 1000, process, "the checkpoint at step 1000")
    finally:
        process.send_signal(signal.SIGKILL)  # as a crash or a lost machine would
        process.wait()
    assert read_status(out)["status"] == "running"
    assert run_state(out) == "interrupted"
    frame = skipped(load_results(tmp_path)).set_index("run")
    assert frame.loc["td3", "status"] == "interrupted"

    code, _, err = run_cli(capsys, *td3_command(out, *args))
    assert code == 0, err
    status = read_status(out)
    assert status["status"] == "complete" and status["resumed_at_steps"][0] >= 1000
    same_files(tmp_path / "whole", out)


@pytest.mark.slow
def test_a_second_writer_is_refused_while_the_first_completes(capsys, tmp_path, hopper_expert):
    out = tmp_path / "td3"
    first = start_cli(td3_command(out, "--steps", "2000"), tmp_path / "first.log")
    wait_for(lambda: run_state(out) == "running", first, "the first run to start")
    code, _, err = run_cli(capsys, *td3_command(out, "--steps", "2000"))
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"is in use by pid {first.pid} on {platform.node()}" in err
    assert first.wait(timeout=600) == 0, (tmp_path / "first.log").read_text()
    assert read_status(out)["status"] == "complete"


def test_a_complete_run_keeps_no_checkpoint_unless_asked(capsys, tmp_path, hopper_expert):
    for name, extra in (("plain", ()), ("kept", ("--keep-checkpoint",))):
        code, _, err = run_cli(capsys, *td3_command(tmp_path / name, "--steps", "600", *extra))
        assert code == 0, err
    assert not (tmp_path / "plain" / CHECKPOINT).exists()
    kept = torch.load(tmp_path / "kept" / CHECKPOINT, weights_only=True)
    assert kept["step"] == 600 and kept["buffer"]["size"] == 600


def test_another_config_is_refused_where_a_checkpoint_waits(
    capsys, tmp_path, monkeypatch, hopper_expert
):
    out = tmp_path / "td3"
    with monkeypatch.context() as patch:
        interrupt_after(patch, lwail.trainer, 500)
        with pytest.raises(KeyboardInterrupt):
            run_cli(capsys, *td3_command(out, "--steps", "600"))
    capsys.readouterr()  # the interrupted run's progress bar
    before = (out / CHECKPOINT).read_bytes()
    code, _, err = run_cli(capsys, *td3_command(out, "--steps", "600", "--set", "td3.tau=0.01"))
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "holds an unfinished run of another config (config.td3.tau 0.005 -> 0.01)" in err
    assert (out / CHECKPOINT).read_bytes() == before
    code, _, err = run_cli(capsys, *td3_command(out, "--steps", "600"))  # the same one resumes
    assert code == 0 and read_status(out)["resumed_at_steps"] == [500], err


@pytest.mark.parametrize("what", ["file", "foreign folder"])
def test_an_out_that_is_not_a_run_folder_is_refused(capsys, tmp_path, hopper_expert, what):
    out = tmp_path / "out"
    if what == "file":
        out.write_text("notes")
        message = "is a file"
    else:
        out.mkdir()
        (out / "notes.txt").write_text("mine")
        message = "is not empty and holds no run"
    code, _, err = run_cli(capsys, *td3_command(out, "--steps", "600"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert what == "file" or sorted(p.name for p in out.iterdir()) == ["notes.txt"]


class DivergingReward(EnvReward):
    """The env's reward, but its "critic" reports a NaN loss at step 300."""

    def after_step(self, step, buffer):
        return {"critic/loss": float("nan")} if step == 300 else {}


def test_force_keeps_the_old_run_until_the_new_one_completes(capsys, tmp_path, hopper_expert):
    out = tmp_path / "td3"
    code, _, err = run_cli(capsys, *td3_command(out, "--steps", "600"))
    assert code == 0, err
    files = lambda: {p.name: p.read_bytes() for p in out.glob("[!.]*")}  # noqa: E731
    old = files()

    diverging = Method(
        "diverging",
        OffPolicyConfig,
        lambda config, run, progress: lwail.trainer.train_off_policy(
            config, DivergingReward(), run, progress
        ),
        "test method",
    )
    with pytest.raises(RunFailed):
        run_method(diverging, scaled(OffPolicyConfig(), "smoke"), out, force=True, progress=False)
    assert files() == old  # the old run, untouched
    assert read_status(tmp_path / "td3.new")["status"] == "failed"  # the rerun, beside it

    code, _, err = run_cli(capsys, *td3_command(out, "--steps", "1000", "--force"))
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["td3"]
    assert read_status(out)["steps"] == 1000 and rows(out / "curve.csv")[-1]["step"] == "1000"


def test_a_force_swap_cut_between_its_renames_is_completed(tmp_path):
    """The old run already moved aside, the new one not yet in place: the next Run on the
    folder puts the complete new run there and deletes the old one."""
    for name, steps in (("run.old", 600), ("run.new", 1000)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "status.json").write_text(
            json.dumps({"status": "complete", "steps": steps})
        )
    with pytest.raises(UserError, match="already holds a complete run"):
        Run(tmp_path / "run", "td3", {})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert read_status(tmp_path / "run")["steps"] == 1000


def test_a_running_folder_reads_running_while_its_lock_is_held(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "status.json").write_text(json.dumps({"status": "running"}))
    lock = FolderLock(folder)
    lock.acquire()
    try:
        assert run_state(folder) == "running"
        with pytest.raises(UserError, match=f"in use by pid {os.getpid()}"):
            FolderLock(folder).acquire()
    finally:
        lock.release()
    assert run_state(folder) == "interrupted"


@pytest.mark.parametrize("name", ["hopper", "ant", "maze2d-umaze"])
def test_an_env_restored_from_its_state_steps_as_the_original(name):
    """MuJoCo's state and the arrays the last step derived (Ant reads its torso position before
    a step), the step count, the generators: the restored env's next steps are the same."""
    task = get_task(name)
    env, copy = task.make_env(), task.make_env()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (150, task.act_dim)).astype(np.float32)
    obs, _ = env.reset(seed=0)
    for action in actions[:100]:
        obs, *_ = env.step(action)
    state = env_state(env, obs, 12.5)
    copy_obs, episode_return = restore_env(copy, state, seed=1)
    assert np.array_equal(copy_obs, obs) and episode_return == 12.5
    for action in actions[100:]:
        (a, *rest_a), (b, *rest_b) = copy.step(action)[:4], env.step(action)[:4]
        assert np.array_equal(a, b) and rest_a == rest_b
    assert copy.unwrapped.np_random.random() == env.unwrapped.np_random.random()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["gail", "airl", "gail-icvf"])
def test_an_interrupted_ppo_run_resumes_from_its_last_evaluation(
    tmp_path, monkeypatch, hopper_expert, name
):
    """The PPO-based methods resume from SB3's and imitation's state: every evaluation is there
    once, the rows before the checkpoint are kept, but the envs restart their episodes, so the
    numbers after it are not an uninterrupted run's."""
    method = get_method(name)
    config = method.config("smoke", task="hopper", seed=0)
    whole = run_method(method, config, tmp_path / "whole", progress=False)

    with monkeypatch.context() as patch:
        interrupt_after(patch, baselines.imitation_methods, 500)  # the second evaluation
        with pytest.raises(KeyboardInterrupt):
            run_method(method, config, tmp_path / "cut", progress=False)
    cut = tmp_path / "cut"
    assert read_status(cut)["reason"] == "interrupted"
    state = torch.load(cut / CHECKPOINT, weights_only=True)  # tensors and containers only
    assert state["step"] == 500
    before = {name: rows(cut / name) for name in ("curve.csv", "train.csv")}
    assert [r["step"] for r in before["curve.csv"]] == ["0", "500"]

    run_method(method, config, cut, progress=False)  # the same command again
    status = read_status(cut)
    assert status["status"] == "complete" and status["resumed_at_steps"] == [500]
    for name, kept in before.items():
        assert rows(cut / name)[: len(kept)] == kept, name
    steps = lambda folder, name: [r["step"] for r in rows(folder / name)]  # noqa: E731
    assert steps(cut, "curve.csv") == steps(whole, "curve.csv") == ["0", "500", "1000", "1500"]
    assert steps(cut, "train.csv") == steps(whole, "train.csv")
    assert not (cut / CHECKPOINT).exists()
