"""Reliability of a run folder: mid-run checkpoints and resuming from them (the resumed files are
an uninterrupted run's, byte for byte but wall times; the PPO-based methods' keep every
evaluation and the rows before the checkpoint; BC starts over), one writer per folder,
interrupted runs read as such, and `--force` keeping the old run until the new one completes."""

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
from stable_baselines3.common.vec_env import VecNormalize

import baselines.common
import baselines.imitation_methods
import baselines.iqlearn
import baselines.lwail_ppo
import baselines.pwil
import baselines.wdail
import lwail.training.loop
from baselines.common import make_venv
from baselines.wdail import CriticOnRollout, state_features
from lwail.checkpoint import CHECKPOINT, env_state, load_checkpoint, restore_env, save_checkpoint
from lwail.config import OffPolicyConfig, has_field, scaled
from lwail.data.demonstrations import expert_demonstrations
from lwail.errors import RunFailed, UserError
from lwail.experiments.registry import get_method
from lwail.lock import FolderLock
from lwail.methods import Method, run_method
from lwail.report.frame import load_results, skipped
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.rewards import EnvReward
from lwail.runs import Run, read_status, run_state
from lwail.tasks import get_task

REPO = Path(__file__).resolve().parents[1]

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
        ("lwail", lwail.training.loop),  # the critic, its schedule and the cached rewards
        ("lwail-curl", lwail.training.loop),  # an encoder trained online
        ("pwil-td3-states", lwail.training.loop),  # a reward kept by an env wrapper
        ("pwil", lwail.training.loop),  # SAC, expert rows in every batch
        ("iqlearn", lwail.training.loop),  # IQ-Learn, an expert batch beside the agent's
    ],
)
def test_an_interrupted_run_resumes_to_an_uninterrupted_runs_files(
    tmp_path, monkeypatch, hopper_expert, name, module
):
    method = get_method(name)
    base = method.config("smoke", task="hopper", seed=0)
    config = method.config(
        "smoke", task="hopper", seed=0, **{k: v for k, v in SMALL.items() if has_field(base, k)}
    )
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


def test_a_run_resumed_twice_records_both_resumes(tmp_path):
    out = tmp_path / "run"
    run = Run(out, "stand-in", {"seed": 0})
    run.begin(resumable=True)
    for step in (100, 200):
        run.log_eval({"step": step, "normalized_score": 1.0})
        save_checkpoint(run, step, None, {})
        run.release()  # the process is killed after its checkpoint
        run = Run(out, "stand-in", {"seed": 0})
        assert run.begin(resumable=True)
        load_checkpoint(run, None)
    run.finish()
    assert read_status(out)["resumed_at_steps"] == [100, 200]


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
            cwd=REPO,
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
        interrupt_after(patch, lwail.training.loop, 500)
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
        lambda config, run, progress: lwail.training.loop.train_off_policy(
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


def logged(path: Path) -> list[tuple[str, list[str]]]:
    """Each row's step and the columns it holds a value in."""
    return [(r["step"], sorted(k for k, v in r.items() if v != "")) for r in rows(path)]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "module"),
    [
        ("gail", baselines.imitation_methods),
        ("airl", baselines.imitation_methods),
        ("gail-icvf", baselines.imitation_methods),
        ("wdail", baselines.common),  # one `learn`, the critic and VecNormalize's statistics
        ("wdail-icvf", baselines.common),
        ("lwail-ppo", baselines.common),  # LWAIL's critic schedule inside a VecEnv
    ],
)
def test_an_interrupted_ppo_run_resumes_from_its_last_evaluation(
    tmp_path, monkeypatch, hopper_expert, name, module
):
    """The PPO-based methods resume from SB3's state and their reward's: every evaluation is
    there once, the rows before the checkpoint are kept, every row logs what it would have,
    but the envs restart their episodes, so the numbers after it are not an uninterrupted
    run's."""
    method = get_method(name)
    config = method.config("smoke", task="hopper", seed=0)
    whole = run_method(method, config, tmp_path / "whole", progress=False)
    assert not (whole / CHECKPOINT).exists()  # a complete run keeps none

    with monkeypatch.context() as patch:
        interrupt_after(patch, module, 500)  # the second evaluation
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
    # the same rows, each with its values: the last update's losses before the checkpoint,
    # and the critic's updates at their steps, are not lost
    assert logged(cut / "train.csv") == logged(whole / "train.csv")
    updates = lambda folder: [r.get("critic/updates") for r in rows(folder / "train.csv")]  # noqa: E731
    assert updates(cut) == updates(whole)  # WDAIL's and LWAIL's critic go on, not over
    assert not (cut / CHECKPOINT).exists()


def test_wdail_critic_state_brings_back_the_observation_statistics(tmp_path, hopper_expert):
    """VecNormalize's statistics and their freeze come back with WDAIL's critic: the resume
    test's rows cannot show them, since the resumed envs restart."""
    config = get_method("wdail").config("smoke")
    task = get_task("hopper")

    def critic_on_rollout(seed: int) -> CriticOnRollout:
        normalizer = VecNormalize(make_venv(task, 1, seed), norm_obs=True, norm_reward=False)
        return CriticOnRollout(
            config=config.critic,
            reward_form="exp",
            demos=expert_demonstrations(task),
            buffer=ReplayBuffer(task.obs_dim, task.act_dim, 8, "cpu"),
            features=state_features(None, normalizer, "cpu"),
            feature_dim=task.obs_dim,
            normalizer=normalizer,
            freeze_obs_norm_after=1,
            run=Run(tmp_path / "run", "wdail", {}),
            device="cpu",
            seed=seed,
        )

    saved, fresh = critic_on_rollout(0), critic_on_rollout(1)
    observations = np.random.default_rng(0).normal(3, 2, (50, task.obs_dim))
    saved.normalizer.obs_rms.update(observations)
    saved.normalizer.training, saved.rollouts = False, 4
    torch.save(saved.state_dict(), tmp_path / "critic.pt")
    fresh.load_state_dict(torch.load(tmp_path / "critic.pt", weights_only=True))
    assert fresh.rollouts == 4 and not fresh.normalizer.training
    assert fresh.normalizer.obs_rms.count == saved.normalizer.obs_rms.count
    pairs = (observations[:5], np.zeros((5, task.act_dim)), observations[5:10])
    x = saved.critic_input(*pairs)  # states through the statistics
    assert torch.equal(fresh.critic_input(*pairs), x)
    assert torch.equal(fresh.critic(x), saved.critic(x))
    assert torch.equal(fresh.generator.get_state(), saved.generator.get_state())


def test_an_interrupted_bc_run_starts_over_to_an_uninterrupted_runs_files(
    tmp_path, monkeypatch, hopper_expert
):
    """BC keeps no checkpoint (a whole run takes seconds to a minute): the same command again
    trains from batch 0, and its files are those of a run never interrupted."""
    method = get_method("bc")
    config = method.config("smoke", task="hopper", seed=0)
    whole = run_method(method, config, tmp_path / "whole", progress=False)
    log_eval = Run.log_eval

    def log_then_stop(run: Run, row: dict) -> None:
        log_eval(run, row)
        if len(run.curve) == 2:  # the second evaluation
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with monkeypatch.context() as patch:
        patch.setattr(Run, "log_eval", log_then_stop)
        with pytest.raises(KeyboardInterrupt):
            run_method(method, config, cut, progress=False)
    assert read_status(cut)["reason"] == "interrupted" and len(rows(cut / "curve.csv")) == 2
    assert not (cut / CHECKPOINT).exists()

    run_method(method, config, cut, progress=False)  # the same command again
    status = read_status(cut)
    assert status["status"] == "complete" and "resumed_at_steps" not in status
    same_files(whole, cut)
    assert len(rows(cut / "curve.csv")) == 4
