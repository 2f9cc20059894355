"""Bad input ends in one line and writes nothing; a run that diverges
or fills the disk ends in one line with its folder saying why; datasets are checked when they
are imported and every time they are loaded; the report counts only runs that reached their
budget."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import platform
import re
import types
import typing
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import d4rl_arrays, run_cli

import lwail.runs
from lwail.config import field_bounds
from lwail.data import store
from lwail.data.random import collect_random
from lwail.data.store import load_episodes, local_dataset_ids
from lwail.errors import UserError
from lwail.experiments.registry import all_methods
from lwail.io import write_with
from lwail.progress import eval_line
from lwail.report.frame import load_results, skipped
from lwail.runs import read_status
from lwail.tasks import get_task

HOPPER = get_task("hopper")


def one_line(err: str) -> str:
    """The error line of a command's stderr, checked to be its only line and no traceback."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


# --- bad input: one line, exit status 2, nothing written ---------------------------------------


@pytest.fixture
def files(tmp_path: Path) -> Path:
    """Bad files a command may be pointed at: random bytes as an encoder, an encoder whose layers
    do not chain, a plain file where a folder should be, a folder nobody may write in."""
    (tmp_path / "random.pt").write_bytes(np.random.default_rng(0).bytes(4000))
    torch.save(
        {
            "net.0.weight": torch.zeros(256, 11),
            "net.0.bias": torch.zeros(256),
            "net.2.weight": torch.zeros(256, 100),  # takes 100 inputs, the first layer gives 256
            "net.2.bias": torch.zeros(256),
        },
        tmp_path / "shapes.pt",
    )
    (tmp_path / "a-file").write_text("not a folder")
    (tmp_path / "read-only").mkdir(mode=0o555)
    return tmp_path


def unwritable(files: Path) -> str:
    """A folder this process cannot write in: a read-only one, or for root (whom permissions
    do not stop) one under /proc, where nothing can be made."""
    if os.access(files / "read-only", os.W_OK):
        return "/proc/lwail-test/run"
    return str(files / "read-only" / "run")


BAD_INPUT = [
    (["train", "td3", "--steps", str(10**20)], "expected a positive integer up to 1000000000"),
    (
        ["train", "lwail", "--encoder", "none", "--subsample", "100000"],
        "subsample 100000 is longer than a ",
    ),
    (["train", "td3", "--set", "td3.batch_size=0"], "td3.batch_size must be a positive integer"),
    (["train", "td3", "--set", "td3.buffer_size=0"], "td3.buffer_size must be an integer in [1, "),
    (["train", "td3", "--set", "td3.policy_delay=0"], "td3.policy_delay must be a positive"),
    (["train", "td3", "--set", "td3.actor_lr=-1e-3"], "td3.actor_lr must be a finite number > 0"),
    (["train", "td3", "--set", "td3.critic_lr=nan"], "td3.critic_lr must be a finite number > 0"),
    (["train", "td3", "--set", "td3.gamma=5"], "td3.gamma must be a number in (0, 1], got 5.0"),
    (["train", "lwail", "--set", "critic.lr=inf"], "critic.lr must be a finite number > 0"),
    (["train", "lwail", "--set", "icvf.gamma=0"], "icvf.gamma must be a number in (0, 1]"),
    (["train", "gail", "--set", "ppo.learning_rate=nan"], "ppo.learning_rate must be a finite"),
    (["train", "td3", "--set", "task=walker2d"], "--set task: give it with --task, not --set"),
    (["train", "lwail", "--encoder", "{files}/random.pt"], "cannot read encoder"),
    (["train", "lwail", "--encoder", "{files}/shapes.pt"], "do not chain"),
    (["train", "td3", "--out", "{files}/a-file"], "a-file is a file"),
    (["train", "td3", "--out", "{files}/a-file/run"], "a-file is a file, not a folder"),
    (["train", "td3", "--out", "{unwritable}"], "cannot write in"),
]


@pytest.mark.parametrize(("args", "message"), BAD_INPUT)
def test_bad_input_is_one_line_exit_2_and_no_run_folder(
    capsys, tmp_path, monkeypatch, files, hopper_expert, args, message
):
    monkeypatch.chdir(tmp_path)
    args = [a.format(files=files, unwritable=unwritable(files)) for a in args]
    out = tmp_path / "run"
    before = sorted(p.name for p in tmp_path.iterdir())
    extra = [] if "--out" in args else ["--out", str(out)]
    code, _, err = run_cli(capsys, *args, *extra, "--scale", "smoke")
    assert code == 2
    assert message in one_line(err)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing else either


def numeric(hint: typing.Any) -> bool:
    if typing.get_origin(hint) in (typing.Union, types.UnionType, tuple):
        return any(numeric(h) for h in typing.get_args(hint) if h is not Ellipsis)
    return hint in (int, float)


def config_classes(cls: type) -> set[type]:
    """`cls`, its dataclass bases and the config classes nested in any of them."""
    found = {base for base in cls.__mro__ if dataclasses.is_dataclass(base)}
    for klass in tuple(found):
        hints = typing.get_type_hints(klass)
        for f in dataclasses.fields(klass):
            if dataclasses.is_dataclass(hints[f.name]):
                found |= config_classes(hints[f.name])
    return found


def method_config_classes() -> set[type]:
    return set().union(*(config_classes(m.config_class) for m in all_methods().values()))


def test_every_numeric_config_field_has_a_range():
    """A new field of any method's config (or of a config nested in one) needs its range in its
    class's FIELD_BOUNDS, which `lwail.config.validate` checks before anything is written."""
    missing = {
        f"{cls.__name__}.{f.name}"
        for cls in method_config_classes()
        for f in dataclasses.fields(cls)
        if numeric(typing.get_type_hints(cls)[f.name]) and f.name not in field_bounds(cls)
    }
    assert missing == set()


def test_every_declared_range_is_of_a_numeric_field_of_its_class():
    """A class bounds its own fields: a range for a field it lacks (a typo, a removed field)
    would bound nothing."""
    stray = {
        f"{cls.__name__}.{name}"
        for cls in method_config_classes()
        for name in vars(cls).get("FIELD_BOUNDS", {})
        if name not in {f.name for f in dataclasses.fields(cls)}
        or not numeric(typing.get_type_hints(cls)[name])
    }
    assert stray == set()


def test_the_eta_of_a_long_budget_formats():
    line = eval_line(500, 10**12, {"return": 1.0, "normalized_score": 2.0}, rate=50.0)
    assert line.endswith("ETA 5555555:33:10")  # hours past 24 (and past year 9999) format


# --- a run that stops: one line, exit status 1, its folder says why -----------------------------


DIVERGING = [
    ("td3", ["--steps", "600", "--set", "td3.critic_lr=1e30"], r"td3/critic_loss is (nan|inf)"),
    ("bc", ["--set", "lr=1e30"], r"bc/loss is (nan|inf) \(BC\)"),
    ("gail", ["--steps", "500", "--set", "ppo.learning_rate=1e30"], r"gen/train/\w+ is nan"),
]


@pytest.mark.parametrize(("method", "options", "loss"), DIVERGING)
def test_a_divergence_is_one_line_naming_the_loss_and_the_run_fails(
    capsys, tmp_path, hopper_expert, method, options, loss
):
    out = tmp_path / "run"
    code, _, err = run_cli(capsys, "train", method, "--scale", "smoke", *options, "--out", str(out))
    assert code == 1 and "Traceback" not in err
    errors = [line for line in err.splitlines() if "lwail: error:" in line]
    assert len(errors) == 1, err
    pattern = (
        rf"lwail: error: run diverged at step \d+: {loss}.*; status failed; log at (?P<log>\S+)$"
    )
    match = re.search(pattern, errors[0])
    assert match, errors[0]
    assert Path(match["log"]) == out / "error.log"
    assert "TrainingDiverged" in (out / "error.log").read_text()
    status = read_status(out)
    assert status["status"] == "failed" and status["reason"].startswith("run diverged at step")


def test_a_full_disk_fails_the_run_in_one_line(capsys, tmp_path, monkeypatch, hopper_expert):
    real = lwail.runs.write_text

    def full_at_the_second_evaluation(path, text):
        if Path(path).name == "curve.csv" and text.count("\n") > 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, text)

    monkeypatch.setattr(lwail.runs, "write_text", full_at_the_second_evaluation)
    out = tmp_path / "run"
    code, _, err = run_cli(capsys, "train", "td3", "--scale", "smoke", "--out", str(out))
    assert code == 1 and "Traceback" not in err
    line = [line for line in err.splitlines() if "lwail: error:" in line]
    assert line == [
        f"lwail: error: run failed: no space left on device writing {out / 'curve.csv'}; "
        f"status failed; log at {out / 'error.log'}"
    ]
    status = read_status(out)
    assert status["status"] == "failed" and "no space left on device" in status["reason"]


def test_torch_failing_on_a_full_disk_is_reported_as_a_full_disk(tmp_path, monkeypatch):
    usage = types.SimpleNamespace(total=1 << 30, used=1 << 30, free=0)
    monkeypatch.setattr("lwail.io.shutil.disk_usage", lambda path: usage)

    def torch_writer(tmp: Path) -> None:
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 704 vs 598")

    with pytest.raises(OSError) as error:
        write_with(tmp_path / "checkpoint.pt", torch_writer)
    assert error.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []


# --- data: refused on import, checked on every load ---------------------------------------------


@pytest.fixture
def minari_root(tmp_path, monkeypatch) -> Path:
    """A fresh, empty Minari root for the test."""
    path = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(path))
    return path


@pytest.fixture(scope="module")
def random_arrays() -> dict[str, np.ndarray]:
    """300 random Hopper transitions as a D4RL-style file holds them."""
    return d4rl_arrays(collect_random(HOPPER, 300, seed=0))


def import_npz(capsys, tmp_path: Path, arrays: dict[str, np.ndarray], name: str = "hop"):
    np.savez(tmp_path / f"{name}.npz", **arrays)
    return run_cli(capsys, "data", "import", "hopper", str(tmp_path / f"{name}.npz"))


BAD_FILES = [
    (lambda a: a.update(terminals=np.stack([a["terminals"]] * 2, 1)), r"terminals have shape"),
    (lambda a: a.update(rewards=a["rewards"][:, None]), r"rewards have shape \(300, 1\)"),
    (lambda a: a.update(actions=3 * a["actions"]), r"actions lie outside the hopper action"),
    (lambda a: a["next_observations"].__setitem__((5, 2), np.nan), "in next_observations"),
]


@pytest.mark.parametrize(("change", "message"), BAD_FILES)
def test_bad_import_files_are_one_line_and_leave_no_dataset(
    capsys, tmp_path, minari_root, random_arrays, change, message
):
    arrays = {key: value.copy() for key, value in random_arrays.items()}
    change(arrays)
    code, _, err = import_npz(capsys, tmp_path, arrays)
    assert code == 2 and re.search(message, one_line(err))
    assert local_dataset_ids() == [] and not list(minari_root.glob(".staging*"))


def test_actions_within_the_tolerance_import(capsys, tmp_path, minari_root, random_arrays):
    arrays = dict(random_arrays, actions=random_arrays["actions"] * 1.001)  # float rounding
    code, _, err = import_npz(capsys, tmp_path, arrays)
    assert code == 0, err


def test_an_import_the_disk_cannot_hold_is_refused_before_writing(
    capsys, tmp_path, minari_root, monkeypatch, random_arrays
):
    full = types.SimpleNamespace(total=1 << 30, used=1 << 30, free=4096)
    monkeypatch.setattr(store.shutil, "disk_usage", lambda path: full)
    code, _, err = import_npz(capsys, tmp_path, random_arrays)
    assert code == 2 and "MiB, " in one_line(err) and "0.0 MiB free" in err
    assert local_dataset_ids() == [] and not list(minari_root.glob(".staging*"))


def test_a_full_disk_while_writing_leaves_no_staging_folder(
    capsys, tmp_path, minari_root, monkeypatch, random_arrays
):
    def no_space(*args, **kwargs):
        raise OSError(errno.ENOSPC, "Driver write request failed")

    monkeypatch.setattr(store.minari, "create_dataset_from_buffers", no_space)
    code, _, err = import_npz(capsys, tmp_path, random_arrays)
    assert code == 2 and "no space left on device" in one_line(err)
    assert local_dataset_ids() == [] and not list(minari_root.glob(".staging*"))


def test_a_crashed_writers_staging_folder_goes_with_the_next_save(
    capsys, tmp_path, minari_root, random_arrays
):
    """A process that crashed (h5py can, on a full disk) leaves its staging folder: the next
    save on the host deletes those of writers that are gone, and leaves a live one's."""
    host = platform.node()
    dead = minari_root / f".staging-{host}-999999999-abc"  # above any pid_max
    alive = minari_root / f".staging-{host}-{os.getpid()}-def"
    for folder in (dead, alive):
        folder.mkdir(parents=True)
    code, _, err = import_npz(capsys, tmp_path, random_arrays)
    assert code == 0, err
    assert not dead.exists() and alive.exists()


def test_a_flipped_byte_fails_verify_and_every_load(capsys, tmp_path, minari_root, random_arrays):
    code, _, err = import_npz(capsys, tmp_path, random_arrays)
    assert code == 0, err
    dataset_id = "lwail/hopper/hop-v0"
    code, out, _ = run_cli(capsys, "data", "verify")
    assert code == 0 and out == f"{dataset_id}: ok\n"

    data = minari_root / dataset_id / "data" / "main_data.hdf5"
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0x01
    data.write_bytes(bytes(raw))

    code, out, err = run_cli(capsys, "data", "verify", dataset_id)
    assert code == 2 and "1 of 1 datasets failed: lwail/hopper/hop-v0" in one_line(err)
    assert "main_data.hdf5 does not match its checksum" in out
    with pytest.raises(UserError, match=r"main_data\.hdf5 does not match its checksum"):
        load_episodes(dataset_id, HOPPER)
    run = tmp_path / "run"
    code, _, err = run_cli(
        capsys, "train", "bc", "--scale", "smoke", "--expert-dataset", dataset_id, "--out", str(run)
    )
    assert code == 2 and "does not match its checksum" in one_line(err) and not run.exists()


def test_verify_names_an_unknown_dataset(capsys, minari_root):
    code, _, err = run_cli(capsys, "data", "verify", "lwail/hopper/nope-v0")
    assert code == 2 and "unknown dataset lwail/hopper/nope-v0" in one_line(err)


# --- the report counts a run only if its curve reached its budget -------------------------------


def write_run(folder: Path, method: str, config: dict, steps: list[int], status: dict) -> None:
    folder.mkdir(parents=True)
    record = {"method": method, "config": {"task": "hopper", "seed": 0, **config}}
    (folder / "config.json").write_text(json.dumps(record))
    rows = "".join(f"{step},{step / 100}\n" for step in steps)
    (folder / "curve.csv").write_text("step,normalized_score\n" + rows)
    (folder / "status.json").write_text(json.dumps({"status": "complete", **status}))


def test_the_report_skips_a_complete_run_whose_curve_stops_short(tmp_path):
    write_run(tmp_path / "td3-short", "td3", {"total_steps": 1000}, [0], {})
    write_run(tmp_path / "td3", "td3", {"total_steps": 1000}, [0, 500, 1000], {})
    # GAIL trains floor(total_steps / rollout) rounds: its last evaluation is short of the budget
    gail = {"total_steps": 10_000, "ppo": {"rollout_steps": 4096}}
    write_run(tmp_path / "gail", "gail", gail, [0, 4096, 8192], {})
    write_run(tmp_path / "gail-short", "gail", gail, [0, 4096], {})
    # BC's steps are gradient batches; its budget is the count status.json records
    write_run(tmp_path / "bc", "bc", {"total_steps": 200_000}, [0, 150, 300], {"steps": 300})
    write_run(tmp_path / "bc-short", "bc", {"total_steps": 200_000}, [0, 150], {"steps": 300})
    reasons = skipped(load_results(tmp_path)).set_index("run")["reason"].to_dict()
    assert reasons == {
        "bc-short": "curve.csv stops at step 150 of its budget 300",
        "gail-short": "curve.csv stops at step 4096 of its budget 10000",
        "td3-short": "curve.csv stops at step 0 of its budget 1000",
    }
