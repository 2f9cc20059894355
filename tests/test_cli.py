"""The `lwail` command as a user runs it: listings, bad input, a smoke run, the expert path."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch
from helpers import run_cli

from lwail.cli import build_parser
from lwail.parsing import resolve_device


def test_envs_lists_every_task(capsys):
    code, out, _ = run_cli(capsys, "envs")
    assert code == 0
    for name in ["hopper", "halfcheetah", "walker2d", "ant", "halfcheetah-mismatch",
                 "maze2d-umaze", "maze2d-medium", "maze2d-large"]:  # fmt: skip
        assert name in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "nope"], "argument METHOD: invalid choice: 'nope' (choose from 'lwail', "),
        (["train", "lwail", "--task", "nope"], "--task: invalid choice: 'nope' (choose from 'ho"),
        (["train", "lwail", "--steps", "-5"], "expected a positive integer, got -5"),
        (["train", "lwail", "--steps", "0"], "expected a positive integer, got 0"),
        (["train", "lwail", "--seed", "x"], "expected a seed >= 0"),
        (["train", "lwail", "--scale", "huge"], "invalid choice: 'huge' (choose from 'paper', "),
        (["train", "lwail", "--device", "gpu"], "expected cpu, cuda, cuda:N or auto, got 'gpu'"),
        (["train", "lwail", "--set", "critic.nope=1"], "unknown config field 'critic.nope'"),
        (["train", "lwail", "--set", "critic.input_form=sum"], "not one of concat, difference"),
        (["train", "lwail", "--set", "eval_episodes=0"], "eval_episodes must be a positive"),
        (["train", "lwail", "--set", "compile=fast"], "'fast' is not one of auto, on, off"),
        (
            ["train", "lwail", "--set", "matmul_precision=low"],
            "'low' is not one of highest, high, medium",
        ),
        (["train", "td3", "--encoder", "none"], "takes no --encoder"),
        (["train", "lwail", "--encoder", "/no/such.pt"], "/no/such.pt does not exist"),
        (["train", "lwail", "--encoder", "pwdic"], "expected auto, none, pwdice, curl or a saved"),
        (["train", "lwail", "--expert-dataset", "lwail/hopper/nope-v0"], "unknown dataset"),
        (["data", "random", "nope"], "argument TASK: invalid choice: 'nope'"),
        (["expert", "train", "nope"], "argument TASK: invalid choice: 'nope'"),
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


def test_train_smoke_from_the_command_line_records_the_device_and_refuses_to_overwrite(
    capsys, tmp_path, hopper_expert
):
    out = tmp_path / "td3"
    torch.set_num_threads(2)  # torch's own default here: `lwail train` must set 1 by itself
    try:
        code, stdout, _ = run_cli(
            capsys, "train", "td3", "--scale", "smoke", "--steps", "600", "--device", "auto",
            "--out", str(out),
        )  # fmt: skip
    finally:
        torch.set_num_threads(1)
    assert code == 0 and "run complete" in stdout
    assert json.loads((out / "status.json").read_text())["status"] == "complete"
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    recorded = json.loads((out / "config.json").read_text())
    assert recorded["config"]["device"] == expected
    assert recorded["machine"]["threads"] == 1
    assert (out / "curve.csv").read_text().splitlines()[0].startswith("step,return")
    code, _, err = run_cli(capsys, "train", "td3", "--scale", "smoke", "--out", str(out))
    assert code == 2 and "already holds a complete run" in err


def test_expert_train_saves_a_policy_that_records_a_dataset(capsys, tmp_path):
    policy = tmp_path / "hopper-td3.pt"
    torch.set_num_threads(2)  # as in the test above: one thread is the command's own default
    try:
        code, _, _ = run_cli(
            capsys, "expert", "train", "hopper", "--scale", "smoke", "--steps", "600",
            "--out", str(policy),
        )  # fmt: skip
    finally:
        torch.set_num_threads(1)
    assert code == 0 and policy.is_file()
    # The file holds the actor of the best evaluation, which replays to that evaluation's return.
    from lwail.rl.td3 import load_actor
    from lwail.tasks import get_task
    from lwail.training.evaluation import evaluate

    actor, meta = load_actor(policy)
    assert json.loads((Path(meta["run"]) / "config.json").read_text())["machine"]["threads"] == 1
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


def all_parsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """{prog: parser} of `parser` and every subcommand under it."""
    found = {parser.prog: parser}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found |= all_parsers(sub)
    return found


def test_every_argument_of_every_command_has_help():
    missing = [
        f"{prog} {action.dest}"
        for prog, parser in all_parsers(build_parser()).items()
        for action in parser._actions
        if not isinstance(action, argparse._SubParsersAction) and not action.help
    ]
    assert not missing


def test_train_help_lists_the_choices_and_the_defaults(capsys):
    code, out, _ = run_cli(capsys, "train", "--help")
    assert code == 0
    text = " ".join(out.split())  # argparse wraps lines
    for expected in [
        "METHOD one of: lwail, lwail-pwdice, lwail-curl",
        "lwail,",
        "--task TASK one of: hopper, halfcheetah",
        "(default: hopper)",
        "--seed SEED the run's seed, an integer >= 0 (default: 0)",
        "--scale {paper,quick,demo,smoke} the budgets",
        "(default: paper)",
        "--threads THREADS torch CPU threads (default 1, as RL Zoo runs",
        "cpu | cuda | cuda:N | auto",
        "(default: cpu)",
        "expert trajectories: N or all (default: 1)",
    ]:
        assert expected in text, expected


def test_version(capsys):
    from importlib.metadata import version

    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and out.strip() == f"lwail {version('lwail')}"


def test_python_dash_m_lwail_is_the_command():
    result = subprocess.run(
        [sys.executable, "-m", "lwail", "--help"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage: lwail ") and "train" in result.stdout


def test_methods_show_lists_the_config_fields_with_type_default_and_doc(capsys):
    code, out, _ = run_cli(capsys, "methods", "--show", "lwail")
    assert code == 0
    lines = out.splitlines()
    at = lines.index("critic.input_form: Literal['concat', 'difference'] = concat")
    assert lines[at + 1].startswith("    'concat': (phi(s), phi(s')), the paper; 'difference'")
    assert "td3.actor_lr: float = 0.0003" in lines
    assert "icvf.lr: float = 0.0003" in lines  # no docstring: no doc line
    assert lines[lines.index("icvf.lr: float = 0.0003") + 1].startswith("icvf.")
    code, out, _ = run_cli(capsys, "methods", "--show", "lwail-noemb")
    assert "encoder: str = none" in out.splitlines()  # the method's own default


def test_methods_show_refuses_an_unknown_method_in_one_line(capsys):
    code, _, err = run_cli(capsys, "methods", "--show", "nope")
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith(
        "lwail methods: error: argument --show: invalid choice: 'nope' (choose from 'lwail', "
    )


def test_device_auto_and_cuda_n(monkeypatch):
    assert build_parser().parse_args(["train", "lwail", "--device", "cuda:1"]).device == "cuda:1"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == "cpu"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    assert resolve_device("auto") == "cuda"
    assert resolve_device("cuda:1") == "cuda:1"


def test_a_cuda_device_torch_does_not_see_is_refused_in_one_line_before_anything_is_written(
    capsys, tmp_path, monkeypatch
):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    out = tmp_path / "run"
    code, _, err = run_cli(capsys, "train", "lwail", "--device", "cuda:1", "--out", str(out))
    assert code == 2 and not out.exists()
    assert err == (
        "lwail: error: --device cuda:1 asked, but torch sees no CUDA device here; use cpu\n"
    )
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    code, _, err = run_cli(capsys, "train", "lwail", "--device", "cuda:1", "--out", str(out))
    assert code == 2 and not out.exists()
    assert "torch sees 1 CUDA device(s), cuda:0 to cuda:0" in err


def test_the_catalog_the_parser_is_built_from_is_the_registries():
    import lwail.config
    import lwail.data.random
    import lwail.tasks
    import lwail.training.encoders
    from lwail import catalog
    from lwail.data import data_cli
    from lwail.experiments import registry

    for listing in registry.METHODS:  # each where its module defines it, as it is listed
        method = {m.name: m for m in importlib.import_module(listing.module).METHODS}[listing.name]
        assert (method.description, method.reward is not None) == listing[2:]
    assert [listing.name for listing in registry.METHODS] == list(registry.all_methods())
    fields = catalog.TaskListing._fields
    tasks = [tuple(getattr(t, f) for f in fields) for t in lwail.tasks.TASKS.values()]
    assert [tuple(listing) for listing in catalog.TASKS] == tasks
    assert tuple(lwail.config.SCALES) == catalog.SCALES
    assert catalog.ENCODERS == lwail.training.encoders.ENCODERS
    assert catalog.TASK_GROUP == lwail.tasks.ENTRY_POINT_GROUP
    assert data_cli.D4RL_SIZE == lwail.data.random.D4RL_SIZE


def test_help_version_and_the_listings_import_no_torch_env_or_numpy():
    # what makes them answer at once: torch alone takes seconds to import
    code = (
        "import contextlib, io, sys\n"
        "from lwail.cli import main\n"
        "for argv in (['--help'], ['--version'], ['methods'], ['envs'], ['train', '--help']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main(argv)\n"
        "heavy = ('torch', 'gymnasium', 'mujoco', 'numpy', 'minari', 'ray', 'pandas')\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_every_option_that_takes_a_value_states_its_default():
    unstated = []
    for prog, parser in all_parsers(build_parser()).items():
        formatter = parser._get_formatter()
        for action in parser._actions:
            if not action.option_strings or action.nargs == 0 or action.required:
                continue
            if "default" not in (formatter._get_help_string(action) or ""):
                unstated.append(f"{prog} {action.option_strings[0]}")
    # lwail/report/report_cli.py's two are its owner's to word
    assert unstated == ["lwail report --suite", "lwail report --context"]


def test_a_flag_states_no_default_of_its_own(capsys):
    code, out, _ = run_cli(capsys, "data", "expert", "--help")
    assert code == 0
    text = " ".join(out.split())
    assert "--deterministic the policy's mean action (default)" in text
    assert "--stochastic sample the policy's actions --seed" in text  # no "(default: True)"


@pytest.mark.parametrize("args", [["envs"], ["methods"], ["methods", "--show", "lwail"]])
def test_a_reader_that_leaves_early_ends_the_command_quietly(args):
    # `lwail envs | head -1` made certain: the pipe has no reader before the command writes
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        result = subprocess.run(
            [sys.executable, "-m", "lwail", *args], stdout=write_end, stderr=subprocess.PIPE
        )
    finally:
        os.close(write_end)
    assert result.stderr.decode() == ""
    assert result.returncode == 1
