"""The suite runner: serial runs of stand-in methods (retries, failures, resume, reuse, the
command line), then real smoke runs through a real local Ray instance (a failing trial, and a
runner killed after its first run and run again)."""

from __future__ import annotations

import io
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from helpers import run_cli

from lwail.config import RunConfig
from lwail.errors import UserError
from lwail.experiments.registry import all_methods
from lwail.experiments.runner import _locked, run_trials
from lwail.experiments.suites import load_suite, plan
from lwail.methods import Method

REPO = Path(__file__).resolve().parents[1]

CALLS: list[str] = []


def fake_train(config: RunConfig, run, progress: bool) -> None:
    CALLS.append(f"fake {config.task} {config.seed}")
    run.record_config({**run.config, "resolved_at_run_time": "x"})  # as LWAIL's encoder_path
    run.begin()
    (run.out / "critic.pt").write_bytes(b"weights")
    run.log_eval({"step": 0, "return": 1.0, "normalized_score": 10.0 + config.seed})
    run.finish()


def broken_train(config: RunConfig, run, progress: bool) -> None:
    CALLS.append(f"broken {config.task} {config.seed}")
    run.begin()
    raise RuntimeError("boom")


def bad_data_train(config: RunConfig, run, progress: bool) -> None:
    CALLS.append(f"bad-data {config.task} {config.seed}")
    raise UserError("unknown dataset 'lwail/hopper/nope-v0'")


@pytest.fixture
def fakes(monkeypatch):
    all_methods()
    stand_ins = [("fake", fake_train), ("broken", broken_train), ("bad-data", bad_data_train)]
    for name, train in stand_ins:
        monkeypatch.setitem(all_methods(), name, Method(name, RunConfig, train, "a test stand-in"))
    CALLS.clear()
    return CALLS


def write_suite(folder: Path, name: str, rows: list[tuple[str, str, str]], seeds="0-1") -> Path:
    text = f'name = "{name}"\ntitle = "t"\ntasks = ["hopper"]\nseeds = "{seeds}"\nscale = "smoke"\n'
    for label, method, options in rows:
        text += f'[[rows]]\nlabel = "{label}"\nmethod = "{method}"\n{options}\n'
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def trials_of(path: Path, storage: Path, **kwargs):
    return plan(load_suite(str(path)), storage=storage, **kwargs)


def test_serial_grid_retries_reports_failures_and_resumes(tmp_path, fakes):
    rows = [("Fake", "fake", ""), ("Broken", "broken", ""), ("Bad data", "bad-data", "")]
    trials = trials_of(write_suite(tmp_path, "grid", rows), tmp_path / "res")
    stream = io.StringIO()
    summary = run_trials(
        trials, storage=tmp_path / "res", executor="serial", max_failures=1, stream=stream
    )
    # A raising trial is retried once; bad input is not retried; neither stops the grid.
    assert sorted(fakes) == sorted(
        [
            "fake hopper 0",
            "fake hopper 1",
            *["broken hopper 0", "broken hopper 1"] * 2,
            "bad-data hopper 0",
            "bad-data hopper 1",
        ]
    )
    counts = summary["counts"]
    assert (counts["trials"], counts["complete"], counts["failed"], counts["ran"]) == (6, 2, 4, 6)
    reasons = {f["trial"]: f["reason"] for f in summary["failed"]}
    assert reasons["grid/smoke/broken/hopper/seed1"] == "RuntimeError: boom"
    assert "unknown dataset" in reasons["grid/smoke/bad-data/hopper/seed0"]
    assert summary["trials"]["grid/smoke/fake/hopper/seed1"]["normalized_score"] == 11.0
    on_disk = json.loads((tmp_path / "res/grid/smoke/summary.json").read_text())
    assert on_disk["failed"] == summary["failed"]
    out = stream.getvalue()
    assert "[1/6] done grid/smoke/fake/hopper/seed0: score 10.0" in out and "ETA" in out
    assert "retrying grid/smoke/broken/hopper/seed0 after: RuntimeError: boom" in out
    assert "FAILED grid/smoke/bad-data/hopper/seed1: unknown dataset" in out
    config = json.loads((tmp_path / "res/grid/smoke/fake/hopper/seed0/config.json").read_text())
    assert config["labels"] == {"suite": "grid", "row": "Fake", "scale": "smoke"}

    done = tmp_path / "res/grid/smoke/fake/hopper/seed0/status.json"
    mtime = done.stat().st_mtime_ns
    fakes.clear()
    again = run_trials(
        trials, storage=tmp_path / "res", executor="serial", max_failures=0, stream=io.StringIO()
    )
    assert not [c for c in fakes if c.startswith("fake")]  # finished runs are not run again
    assert done.stat().st_mtime_ns == mtime
    assert again["counts"]["already"] == 2 and again["counts"]["failed"] == 4


def test_an_identical_run_of_another_suite_is_copied_not_rerun(tmp_path, fakes):
    storage = tmp_path / "res"
    first = trials_of(write_suite(tmp_path, "first", [("Fake", "fake", "")]), storage)
    run_trials(first, storage=storage, executor="serial", stream=io.StringIO())
    assert len(fakes) == 2
    rows = [("Same", "fake", ""), ("Other", "fake", "options = { eval_episodes = 3 }")]
    second = trials_of(write_suite(tmp_path, "second", rows), storage)
    summary = run_trials(second, storage=storage, executor="serial", stream=io.StringIO())
    assert len(fakes) == 4  # only the rows whose config differs ran
    assert summary["counts"]["reused"] == 2 and summary["counts"]["complete"] == 4
    copy = storage / "second/smoke/same/hopper/seed1"
    config = json.loads((copy / "config.json").read_text())
    assert config["labels"] == {"suite": "second", "row": "Same", "scale": "smoke"}
    assert config["reused_from"] == "first/smoke/fake/hopper/seed1"
    assert json.loads((copy / "status.json").read_text())["status"] == "complete"
    assert pd.read_csv(copy / "curve.csv")["normalized_score"].tolist() == [11.0]
    assert (copy / "critic.pt").read_bytes() == b"weights"
    third = trials_of(write_suite(tmp_path, "third", [("Fake", "fake", "")]), storage)
    run_trials(third, storage=storage, executor="serial", reuse=False, stream=io.StringIO())
    assert len(fakes) == 6


def test_one_runner_per_suite_folder(tmp_path, fakes):
    trials = trials_of(write_suite(tmp_path, "grid", [("Fake", "fake", "")]), tmp_path)
    with _locked(tmp_path / "grid/smoke"), pytest.raises(UserError, match="another lwail suite"):
        run_trials(trials, storage=tmp_path, executor="serial", stream=io.StringIO())
    assert not fakes


def test_suite_list(capsys):
    code, out, _ = run_cli(capsys, "suite", "list")
    assert code == 0
    for name in ["table4", "table5", "table6", "table7", "table8", "table9", "table10"]:
        assert f"\n{name} " in out
    assert "figure8" in out and "figure9" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["table99"], "unknown suite 'table99'"),
        (["table4", "--seeds", "0-x"], "bad seed range '0-x'"),
        (["table4", "--methods", "bc"], "has no row with method 'bc'"),
        (["table4", "--executor", "dask"], "invalid choice: 'dask'"),
        (["table4", "--max-failures", "-1"], "expected an integer >= 0"),
        (["table4", "--executor", "serial", "--address", "auto"], "--address joins a Ray"),
    ],
)
def test_bad_suite_run_input_is_one_line(capsys, tmp_path, args, message):
    code, _, err = run_cli(capsys, "suite", "run", *args, "--out", str(tmp_path / "res"))
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not (tmp_path / "res").exists()


def test_unimplemented_methods_are_named(capsys, tmp_path):
    path = write_suite(tmp_path, "later", [("TD3", "td3", ""), ("Later", "not-yet", "")])
    args = ["suite", "run", str(path), "--out", str(tmp_path / "res")]
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and "not implemented yet: not-yet (row 'Later')" in err
    assert "run the others with --methods td3" in err
    code, out, _ = run_cli(capsys, *args, "--methods", "td3", "--dry-run")
    assert code == 0
    assert "not in this slice: Later (not-yet: not implemented yet)" in out
    assert "later/smoke/td3/hopper/seed1" in out and "2 trials" in out


def test_suite_run_serial_from_the_command_line(capsys, tmp_path, fakes):
    path = write_suite(tmp_path, "grid", [("Fake", "fake", ""), ("Broken", "broken", "")])
    args = ["suite", "run", str(path), "--executor", "serial", "--out", str(tmp_path / "res")]
    code, out, _ = run_cli(capsys, *args, "--rows", "Fake")
    assert code == 0 and "not in this slice: Broken" in out
    code, out, _ = run_cli(capsys, *args, "--max-failures", "0")
    assert code == 1
    assert "4 trials: 2 complete (2 already, 0 reused, 0 new), 2 failed" in out
    code, out, _ = run_cli(capsys, *args, "--dry-run")
    assert "grid/smoke/fake/hopper/seed1" in out and "complete" in out and "failed" in out


def test_local_ray_options_are_refused_beside_a_cluster_address(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")  # as Ray's tools read it: no --address
    path = write_suite(tmp_path, "joined", [("TD3", "td3", "")], seeds="0")
    args = ["suite", "run", str(path), "--num-cpus", "2", "--out", str(tmp_path / "res")]
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--num-cpus sizes a local Ray instance; the cluster at '127.0.0.1:1'" in err


# --- a real Ray instance -------------------------------------------------------------------

QUICK_TD3 = "options = { total_steps = 600, eval_every = 300 }"


@pytest.fixture(scope="module")
def ray_address(private_data_home):
    """One local Ray instance (2 CPUs) for the module; the runner uses it as it is, and a
    runner in a subprocess joins it through --address."""
    import ray

    from lwail.experiments.runner import start_ray

    started = start_ray(num_cpus=2)
    yield ray.get_runtime_context().gcs_address
    if started:
        ray.shutdown()


@pytest.mark.slow
def test_a_grid_on_ray_where_one_trial_raises(tmp_path, ray_address):
    # a critic learning rate of 1e30 passes config validation and diverges two TD3 updates
    # in: a trial that fails mid-run.
    rows = [
        ("TD3", "td3", QUICK_TD3),
        ("Broken", "td3", QUICK_TD3.replace("}", ", td3.critic_lr = 1e30 }")),
    ]
    trials = trials_of(write_suite(tmp_path, "ray", rows, seeds="0"), tmp_path / "res")
    stream = io.StringIO()
    summary = run_trials(
        trials, storage=tmp_path / "res", executor="ray", max_failures=1, stream=stream
    )
    assert summary["counts"]["complete"] == 1 and summary["counts"]["failed"] == 1
    assert summary["failed"][0]["trial"] == "ray/smoke/broken/hopper/seed0"
    assert "run diverged at step 502" in summary["failed"][0]["reason"]
    assert "retrying ray/smoke/broken/hopper/seed0" in stream.getvalue()
    done = tmp_path / "res/ray/smoke/td3/hopper/seed0"
    assert pd.read_csv(done / "curve.csv")["step"].tolist() == [0, 300, 600]
    config = json.loads((done / "config.json").read_text())
    assert config["labels"] == {"suite": "ray", "row": "TD3", "scale": "smoke"}
    assert config["machine"]["threads"] == 1
    assert config["machine"]["niceness"] == 0  # not Ray's 15, which others' work starves


def wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.time() + timeout
    while not condition():
        if time.time() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.1)


def status_of(folder: Path) -> str | None:
    try:
        return json.loads((folder / "status.json").read_text())["status"]
    except (OSError, ValueError, KeyError):
        return None


@pytest.mark.slow
def test_a_killed_grid_resumes_without_redoing_finished_runs(tmp_path, ray_address):
    import ray

    path = write_suite(tmp_path, "resume", [("TD3", "td3", QUICK_TD3)], seeds="0-1")
    storage = tmp_path / "res"
    folders = [storage / f"resume/smoke/td3/hopper/seed{seed}" for seed in (0, 1)]
    command = [
        sys.executable,
        "-m",
        "lwail.cli",
        "suite",
        "run",
        str(path),
        "--out",
        str(storage),
        "--address",
        ray_address,
        "--max-concurrent",
        "1",
    ]
    runner = subprocess.Popen(
        command,
        cwd=REPO,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: "complete" in map(status_of, folders), 300, "a first complete run")
    finally:
        os.killpg(runner.pid, signal.SIGKILL)  # the runner, as a crash or a lost machine would
        runner.wait()
    states = [status_of(f) for f in folders]
    assert states.count("complete") == 1, states  # the other was still running or not started
    first = folders[states.index("complete")]
    stamps = {name: (first / name).stat().st_mtime_ns for name in ("status.json", "curve.csv")}
    # The killed driver's trial dies with its job; wait until its CPU is free again.
    wait_for(lambda: ray.available_resources().get("CPU", 0) >= 2, 60, "the killed trial to end")

    summary = run_trials(
        trials_of(path, storage), storage=storage, executor="ray", stream=io.StringIO()
    )
    assert summary["counts"]["already"] == 1 and summary["counts"]["complete"] == 2
    assert {name: (first / name).stat().st_mtime_ns for name in stamps} == stamps
    runs = sorted(p.parent for p in storage.glob("resume/smoke/*/*/seed*/status.json"))
    assert runs == folders  # every run exactly once
    for folder in folders:
        assert status_of(folder) == "complete"
        assert pd.read_csv(folder / "curve.csv")["step"].tolist() == [0, 300, 600]


@pytest.mark.slow
def test_the_demo_runs_end_to_end_with_the_bundled_expert(capsys, tmp_path, ray_address):
    results, home = tmp_path / "results", tmp_path / "home"
    args = ["demo", "--scale", "smoke", "--results", str(results), "--home", str(home)]
    code, out, err = run_cli(capsys, *args)
    assert code == 0, err
    assert out.strip().splitlines()[-1].endswith(f"report: {results}/report/REPORT.md "
                                                 f"({results}/report/REPORT.pdf)")  # fmt: skip
    record = json.loads((results / "demo.json").read_text())
    assert record["runs"]["complete"] == 6 and len(record["steps_s"]) == 6
    assert sorted(record["smoke_curves"]) == ["BC", "GAIL", "LWAIL"]
    report = (results / "report" / "REPORT.md").read_text()
    assert "Demo: LWAIL, BC and GAIL on Hopper" in report
    assert list((results / "report" / "figures").glob("demo-smoke-curves.*"))
    # LWAIL used the ICVF the demo trained in its own home, on the bundled expert's episode.
    config = json.loads((results / "demo/smoke/lwail/hopper/seed1/config.json").read_text())
    assert config["config"]["encoder_path"].startswith(str(home / "encoders"))
    meta = json.loads((home / "minari/lwail/hopper/expert-v0/data/metadata.json").read_text())
    assert meta["lwail"]["policy"].endswith("experts/hopper-td3.pt")
    assert os.environ["LWAIL_CACHE"] != str(home)  # the data home is restored afterwards
    # A rerun keeps every run and remakes the report.
    code, out, _ = run_cli(capsys, *args)
    assert code == 0 and "6 complete already, 0 to run" in out


def test_the_demo_refuses_a_missing_expert_and_writes_nothing(capsys, tmp_path):
    code, _, err = run_cli(
        capsys, "demo", "--expert", str(tmp_path / "none.pt"), "--results", str(tmp_path / "r")
    )
    assert code == 2 and err.count("\n") == 1 and "no expert policy at" in err
    assert not (tmp_path / "r").exists()


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_for_output(process: subprocess.Popen, text: str, timeout: float) -> None:
    """Read `process`'s stdout until a line holds `text` (then keep draining it, so that the
    process never blocks on a full pipe)."""
    seen = threading.Event()
    lines: list[str] = []

    def read() -> None:
        for line in process.stdout:
            lines.append(line)
            if text in line:
                seen.set()

    threading.Thread(target=read, daemon=True).start()
    if not seen.wait(timeout):
        raise AssertionError(f"no {text!r} after {timeout} s:\n{''.join(lines)[-2000:]}")


@pytest.mark.slow
def test_a_suite_joins_a_running_cluster_and_reports_each_evaluation_to_tune(tmp_path):
    """A cluster as a user starts one (`ray start --head`, on loopback); the runner, given no
    --address, joins it through RAY_ADDRESS; Tune gets every evaluation as the run logs it."""
    port = free_port()
    env = {
        **os.environ,
        "RAY_AUTH_TOKEN": secrets.token_hex(32),  # the cluster's secret, so nothing in ~/.ray
        "RAY_USAGE_STATS_ENABLED": "0",
        "RAY_worker_niceness": "0",  # beside the other tests' work, not starved at 15
    }
    session = tempfile.mkdtemp(prefix="lwail-head-")  # short: Ray's socket paths fit 107 bytes
    # The ray CLI beside this interpreter; a session of its own, so that the cluster's
    # processes (fate-sharing with the `--block`ing head) are stopped by their group alone:
    # `ray stop` would stop every Ray instance on the machine.
    head = subprocess.Popen(
        [str(Path(sys.executable).parent / "ray"), "start", "--head", "--block",
         "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus", "1",
         "--include-dashboard", "false", "--disable-usage-stats", "--temp-dir", session],
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip
    try:
        wait_for_output(head, "Ray runtime started", 120)
        path = write_suite(tmp_path, "joined", [("TD3", "td3", QUICK_TD3)], seeds="0")
        storage = tmp_path / "res"
        runner = subprocess.run(
            [sys.executable, "-m", "lwail.cli", "suite", "run", str(path), "--out", str(storage)],
            env={**env, "RAY_ADDRESS": f"127.0.0.1:{port}"},
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        head.wait(timeout=60)
        shutil.rmtree(session, ignore_errors=True)
    assert runner.returncode == 0, runner.stdout + runner.stderr
    assert "1 trials: 1 complete (0 already, 0 reused, 1 new)" in runner.stdout
    curve = pd.read_csv(storage / "joined/smoke/td3/hopper/seed0/curve.csv")
    [results] = storage.glob("joined/smoke/_tune/*/*/result.json")
    reports = [json.loads(line) for line in results.read_text().splitlines()]
    assert [r["status"] for r in reports] == ["running"] * len(curve) + ["complete"]
    assert [r["step"] for r in reports[:-1]] == curve["step"].tolist() == [0, 300, 600]
    scores = [r["normalized_score"] for r in reports[:-1]]
    assert scores == pytest.approx(curve["normalized_score"].tolist())
