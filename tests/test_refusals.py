"""The probe. Every refusal, from every command, is one line
(`lwail: error: ...`, or argparse's `lwail COMMAND: error: ...`), exit status 2, no traceback,
and nothing written, and it comes before any work: counts, sizes, seeds and threads against
what is meaningful and what the machine can hold, output paths against what can be written,
foreign files against the shapes they must have. A full disk ends in one line too (exit 1), a
reader that leaves a pipe ends the command quietly, and a long or non-ASCII path just works.

A new command or option adds its bad values to REFUSED.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from helpers import run_cli

import lwail.io
import lwail.memory
from lwail.rl.td3 import Actor, save_actor
from lwail.training.encoders import check_path

MEMORY = 4 * 2**30
"""The machine memory the cases run against: the estimates' refusals must not hang on the
test machine's RAM (a 1e9-step dataset fits in some)."""
ERROR_LINE = re.compile(r"lwail( [a-z]+)*: error: ")
LONG_PATH = "/".join(["d" * 200] * 25)
"""5000 bytes: past Linux's PATH_MAX (4096) whatever the folder it starts in."""


def one_error_line(err: str) -> str:
    """The one line of a refusal's stderr, checked to be its only one and no traceback."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and ERROR_LINE.match(lines[0]), err
    return lines[0]


def snapshot(*roots: Path) -> dict[str, tuple[int, int] | None]:
    """Every folder under `roots`, and every file with its size and modification time. A run
    folder's `.lock` is left out: a writer's lock file stays in its folder by design
    (`lwail.lock`)."""
    found: dict[str, tuple[int, int] | None] = {}
    for root in roots:
        for path in [root, *root.rglob("*")]:
            if path.is_dir():
                found[str(path)] = None
            elif path.name != ".lock":
                stat = path.lstat()
                found[str(path)] = (stat.st_size, stat.st_mtime_ns)
    return found


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """What the cases point the commands at: actors right and wrong, encoders a pickle or of 0
    units, a cut-short .npz, a suite of bad bytes, broken run folders, a file, an empty
    folder."""
    folder = tmp_path_factory.mktemp("refusal-files")
    save_actor(Actor(11, 3, 1.0, (8, 8)), folder / "actor.pt", {"task": "hopper"})
    save_actor(Actor(5, 3, 1.0, (8, 8)), folder / "wrong-dims.pt", {})
    payload = torch.load(folder / "actor.pt", weights_only=True)
    torch.save({k: v for k, v in payload.items() if k != "obs_dim"}, folder / "keyless.pt")
    squares = {key: torch.zeros(3, 3) for key in payload["state_dict"]}
    torch.save({**payload, "state_dict": squares}, folder / "wrong-weights.pt")
    torch.save({"code": RunsCode()}, folder / "pickle.pt")
    torch.save(
        {"net.0.weight": torch.zeros(0, 11), "net.0.bias": torch.zeros(0),
         "net.2.weight": torch.zeros(0, 0), "net.2.bias": torch.zeros(0)},
        folder / "zero-units.pt",
    )  # fmt: skip
    arrays = {"observations": np.zeros((10, 11)), "actions": np.zeros((10, 3))}
    np.savez(folder / "whole.npz", **arrays)
    whole = (folder / "whole.npz").read_bytes()
    (folder / "truncated.npz").write_bytes(whole[: len(whole) // 2])
    (folder / "bad.toml").write_bytes(b'name = "bad"\ntitle = "\xff\xfe"\n')
    (folder / "a-file").write_text("not a folder")
    (folder / "empty").mkdir()
    broken = folder / "config-lacks-its-config"  # an unfinished run whose config.json is cut
    broken.mkdir()
    (broken / "config.json").write_text('{"method": "td3"}')
    (broken / "status.json").write_text('{"status": "running"}')
    (broken / "checkpoint.pt").write_bytes(b"not a checkpoint")
    (folder / "lock-is-a-folder" / ".lock").mkdir(parents=True)
    return folder


class RunsCode:
    """What a pickle may hold: an object whose unpickling calls a function."""

    def __reduce__(self) -> tuple[Callable[..., object], tuple[str]]:
        return print, ("unpickled",)


@pytest.fixture(autouse=True)
def on_a_small_machine(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Each case in its own working directory (where default outputs go) on a machine of
    MEMORY bytes."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(lwail.memory, "machine_memory", lambda device="cpu": MEMORY)


SMOKE_TD3 = ["train", "td3", "--scale", "smoke", "--steps", "600"]
ICVF = ["icvf", "train", "hopper", "--scale", "smoke", "--steps", "2"]
EXPERT = ["data", "expert", "hopper", "--policy"]
DEMO = ["demo", "--expert", "{files}/actor.pt"]

REFUSED: dict[str, tuple[list[str], str]] = {
    # item 1: counts, sizes, seeds and threads, before any data is made or training starts
    "random --size past the budget": (
        ["data", "random", "hopper", "--size", "1000000000000"],
        "expected a positive integer up to 1000000000, got 1000000000000",
    ),
    "random --size past memory": (
        ["data", "random", "hopper", "--size", "900000000"],
        "a random dataset of 900000000 steps would need at least 92.2 GiB of memory",
    ),
    "random --seed -1": (
        ["data", "random", "hopper", "--size", "10", "--seed", "-1"],
        "expected a seed >= 0, got -1",
    ),
    "icvf --dataset-size past the budget": (
        [*ICVF, "--dataset-size", "1000000000000"],
        "expected a positive integer up to 1000000000",
    ),
    "icvf --dataset-size past memory": (
        [*ICVF, "--dataset-size", "900000000", "--out", "enc/phi.pt"],
        "ICVF on 900000000 random transitions would need at least 313.5 GiB of memory",
    ),
    "icvf --dataset-size 2": (
        [*ICVF, "--dataset-size", "2", "--out", "enc/phi.pt"],
        "--dataset-size 2 is smaller than one ICVF batch (256 transitions)",
    ),
    "icvf --steps 10**20": (
        ["icvf", "train", "hopper", "--steps", str(10**20)],
        "expected a positive integer up to 1000000000, got 100000000000000000000",
    ),
    "train --seed 2**64": (
        [*SMOKE_TD3, "--seed", "18446744073709551616"],
        "expected a seed >= 0 up to 2147483647, got 18446744073709551616",
    ),
    "train --seed -1": ([*SMOKE_TD3, "--seed", "-1"], "expected a seed >= 0, got -1"),
    "train --threads 100000": (
        [*SMOKE_TD3, "--threads", "100000"],
        "argument --threads: expected at most this machine's",
    ),
    "train --seeds 0-100000000": (
        [*SMOKE_TD3, "--seeds", "0-100000000"],
        "100000001 seeds, each a run; at most 1000 at once",
    ),
    "train --seeds past memory": (
        ["train", "td3", "--seeds", "0-99", "--out", "seeds"],
        "100 seeds of this run would need at least 10.3 GiB of memory",
    ),
    "suite --seeds 0-100000000": (
        ["suite", "run", "demo", "--seeds", "0-100000000", "--dry-run"],
        "100000001 seeds",
    ),
    "demo --seeds 0-100000000": ([*DEMO, "--seeds", "0-100000000"], "100000001 seeds"),
    "train td3.hidden past memory": (
        [*SMOKE_TD3, "--set", "td3.hidden=1000000,1000000"],
        "(networks 14.6 TiB,",
    ),
    "train td3.batch_size past memory": (
        [*SMOKE_TD3, "--set", "td3.batch_size=100000000"],
        "batches 381.5 GiB",
    ),
    "train td3.buffer_size past the budget": (
        [*SMOKE_TD3, "--set", "td3.buffer_size=99999999999999"],
        "td3.buffer_size must be an integer in [1, 1000000000], got 99999999999999",
    ),
    "train --steps 10**20": ([*SMOKE_TD3[:4], "--steps", str(10**20)], "up to 1000000000"),
    "expert --noise nan": (
        [*EXPERT, "{files}/actor.pt", "--noise", "nan"],
        "expected a finite number >= 0, got nan",
    ),
    "expert --noise inf": (
        [*EXPERT, "{files}/actor.pt", "--noise", "inf"],
        "expected a finite number >= 0, got inf",
    ),
    "expert --episodes past memory": (
        [*EXPERT, "{files}/actor.pt", "--episodes", "100000000"],
        "100000000 episodes of 1000 steps would need at least 10.0 TiB of memory",
    ),
    # item 1: outputs, before any work
    "expert train --out /proc": (
        ["expert", "train", "hopper", "--scale", "smoke", "--out", "/proc/lwail/x.pt"],
        "policy file (--out) /proc/lwail/x.pt: cannot write in /proc",
    ),
    "icvf --out under a file": (
        [*ICVF, "--out", "{files}/a-file/phi.pt"],
        "a-file/phi.pt: {files}/a-file is a file, not a folder",
    ),
    "icvf --out a folder": ([*ICVF, "--out", "{files}/empty"], "empty is a folder; name a file"),
    "report --out a file": (
        ["report", "--results", "{files}/empty", "--out", "{files}/a-file"],
        "report folder (--out) {files}/a-file: {files}/a-file is a file, not a folder",
    ),
    "demo --home a file": (
        [*DEMO, "--home", "{files}/a-file", "--results", "results"],
        "data home (--home) {files}/a-file: {files}/a-file is a file",
    ),
    "demo --results a file": (
        [*DEMO, "--home", "home", "--results", "{files}/a-file"],
        "results folder (--results) {files}/a-file: {files}/a-file is a file",
    ),
    "demo --expert of the wrong shape": (
        [*DEMO, "--expert", "{files}/wrong-dims.pt", "--home", "home", "--results", "results"],
        "maps 5-dim observations to 3-dim actions; hopper has 11 and 3",
    ),
    "demo --expert without a key": (
        [*DEMO, "--expert", "{files}/keyless.pt", "--home", "home", "--results", "results"],
        "keyless.pt is an lwail TD3 actor without obs_dim",
    ),
    "suite --dry-run --out a file": (
        ["suite", "run", "demo", "--dry-run", "--out", "{files}/a-file"],
        "storage (--out) {files}/a-file: {files}/a-file is a file, not a folder",
    ),
    "train --out ''": ([*SMOKE_TD3, "--out", ""], "argument --out: expected a path, got an empty"),
    "train --out of a 300-byte name": (
        [*SMOKE_TD3, "--out", "a" * 300],
        "is 300 bytes long; this filesystem holds names of up to 255",
    ),
    "train --out past PATH_MAX": ([*SMOKE_TD3, "--out", LONG_PATH], "holds paths of up to"),
    "train --out not UTF-8": (
        [*SMOKE_TD3, "--out", "bad\udcffname"],
        "expected a path of UTF-8 text, got b'bad\\xffname'",
    ),
    "td3 --expert-dataset": (
        [*SMOKE_TD3, "--expert-dataset", "nope/nope/nope-v0"],
        "method td3 learns from the true reward, not from expert data: it takes no "
        "--expert-dataset",
    ),
    "td3 --trajectories": ([*SMOKE_TD3, "--trajectories", "all"], "takes no --trajectories"),
    # item 2: broken and foreign files
    "suite file not UTF-8": (
        ["suite", "run", "{files}/bad.toml", "--dry-run"],
        "bad.toml: not valid TOML: byte 22 is not UTF-8",
    ),
    "run folder whose config.json lacks its config": (
        [*SMOKE_TD3, "--out", "{files}/config-lacks-its-config"],
        "holds an unfinished run of another config (config None -> ",
    ),
    "run folder whose .lock is a folder": (
        [*SMOKE_TD3, "--out", "{files}/lock-is-a-folder"],
        ".lock cannot be opened as a lock file (Is a directory); remove it",
    ),
    "policy of the wrong dims": (
        [*EXPERT, "{files}/wrong-dims.pt"],
        "maps 5-dim observations to 3-dim actions; hopper has 11 and 3",
    ),
    "policy without a key": ([*EXPERT, "{files}/keyless.pt"], "TD3 actor without obs_dim"),
    "policy of the wrong weights": (
        [*EXPERT, "{files}/wrong-weights.pt"],
        "net.0.bias is (3, 3); an actor from 11-dim observations through hidden (8, 8) to "
        "3-dim actions needs (8,)",
    ),
    "policy a pickle": (
        [*EXPERT, "{files}/pickle.pt"],
        "cannot read policy {files}/pickle.pt: UnpicklingError: Weights only load failed",
    ),
    "encoder a pickle": (
        ["icvf", "check", "{files}/pickle.pt", "--task", "hopper", "--no-write"],
        "cannot read encoder {files}/pickle.pt: UnpicklingError: Weights only load failed",
    ),
    "encoder of 0 units (train)": (
        ["train", "lwail", "--scale", "smoke", "--encoder", "{files}/zero-units.pt"],
        "hold a layer of 0 units",
    ),
    "encoder of 0 units (check)": (
        ["icvf", "check", "{files}/zero-units.pt", "--task", "hopper", "--no-write"],
        "hold a layer of 0 units",
    ),
    "import of a cut-short .npz": (
        ["data", "import", "hopper", "{files}/truncated.npz"],
        "truncated.npz cannot be read: BadZipFile: File is not a zip file",
    ),
}


@pytest.mark.parametrize(("args", "message"), REFUSED.values(), ids=REFUSED.keys())
def test_a_refusal_is_one_line_exit_2_before_any_work(
    capsys, tmp_path, files, private_data_home, args, message
):
    args = [arg.format(files=files) for arg in args]
    roots = (tmp_path, files, private_data_home)
    before = snapshot(*roots)
    code, _, err = run_cli(capsys, *args)
    assert code == 2, err
    assert message.format(files=files) in one_error_line(err)
    assert snapshot(*roots) == before


def test_a_download_without_a_network_is_one_line_saying_what_was_tried(
    capsys, tmp_path, private_data_home, monkeypatch
):
    """huggingface_hub retries each request 5 times, each retry a warning: all collapse into
    the error. Its waits are skipped, and its endpoint is a port nothing listens on, as
    `HF_ENDPOINT` would set it; the retrying is the library's own."""
    import huggingface_hub.constants
    import huggingface_hub.utils._http

    monkeypatch.setattr(huggingface_hub.constants, "ENDPOINT", "http://127.0.0.1:9")
    monkeypatch.setattr(huggingface_hub.utils._http.time, "sleep", lambda seconds: None)
    before = snapshot(tmp_path, private_data_home)
    code, _, err = run_cli(capsys, "data", "download", "mujoco/hopper/expert-v0")
    assert code == 2
    line = one_error_line(err)
    assert line.startswith("lwail: error: dataset mujoco/hopper/expert-v0 could not be downloaded")
    assert line.endswith("; tried GET http://127.0.0.1:9/api/datasets 6 times")
    assert snapshot(tmp_path, private_data_home) == before


def lwail_process(*args: str, **run: Any) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run([sys.executable, "-m", "lwail", *args], stderr=subprocess.PIPE, **run)


def test_a_cluster_nobody_runs_is_one_line_naming_it(tmp_path):
    # a subprocess: a failed `ray.init` must not leave this one's Ray half set up; and none of
    # the user's Ray settings, which would have it wait on the address for its token
    env = {key: value for key, value in os.environ.items() if not key.startswith("RAY_")}
    args = ["suite", "run", "demo", "--scale", "smoke", "--address", "127.0.0.1:1", "--out", "res"]
    done = lwail_process(*args, cwd=tmp_path, env=env, timeout=120)
    assert done.returncode == 2
    assert "cannot join the Ray cluster at '127.0.0.1:1'" in one_error_line(done.stderr.decode())


@pytest.mark.parametrize("args", [["methods", "--show", "td3"], ["envs"], ["data", "list"]])
def test_a_reader_that_leaves_ends_the_command_quietly(tmp_path, args):
    # `lwail ... | head -0`, made certain: the pipe has no reader before the command writes
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        done = lwail_process(*args, stdout=write_end, cwd=tmp_path, timeout=120)
    finally:
        os.close(write_end)
    assert done.stderr.decode() == "" and done.returncode == 1


@pytest.fixture
def full_disk(monkeypatch: pytest.MonkeyPatch) -> Callable[[Callable[[Path], bool]], None]:
    """`full_disk(where)`: every atomic write (`lwail.io.atomic_path`, which every file the
    commands write goes through) of a path `where` holds fails as on a full disk."""
    real = lwail.io.atomic_path

    def fill(where: Callable[[Path], bool]) -> None:
        @contextlib.contextmanager
        def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
            if where(Path(path)):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
            with real(path) as tmp:
                yield tmp

        monkeypatch.setattr(lwail.io, "atomic_path", atomic_path)

    return fill


FULL_DISK = {
    "icvf train": ([*ICVF, "--dataset-size", "256", "--out", "enc/phi.pt"], "enc"),
    "expert train": (
        ["expert", "train", "hopper", "--scale", "smoke", "--steps", "500", "--out", "pol/x.pt"],
        "pol",
    ),
    "report": (["report", "--results", "{files}/empty", "--out", "report"], "report"),
}
"""Each command, and the folder of what it makes, where the disk is full: the files it writes
elsewhere first (a dataset, a run folder) are written."""


@pytest.mark.parametrize(("args", "made"), FULL_DISK.values(), ids=FULL_DISK.keys())
def test_a_full_disk_is_one_line(capsys, tmp_path, files, full_disk, args, made):
    folder = (tmp_path / made).resolve()
    full_disk(lambda path: path.parent.resolve() == folder)
    code, _, err = run_cli(capsys, *[arg.format(files=files) for arg in args])
    assert code == 1 and "Traceback" not in err, err
    # the work's progress bars are on stderr too, above the line
    (line,) = [line for line in err.splitlines() if ERROR_LINE.match(line)]
    pattern = rf"lwail: error: no space left on device writing {made}/\S+; "
    assert re.fullmatch(pattern + "free some space and run it again", line), line
    assert [p.name for p in folder.glob("*") if not p.name.startswith(".")] == []


def test_a_long_non_ascii_path_just_works(capsys, tmp_path):
    out = tmp_path / ("ñ" * 120) / ("d" * 250) / "φ.pt"  # names of 240 and 250 bytes
    code, stdout, err = run_cli(capsys, *ICVF, "--dataset-size", "256", "--out", str(out))
    assert code == 0, err
    assert out.is_file() and f"encoder saved: {out}" in stdout
    assert "verdict: NOT a trained embedding" in stdout  # the check ends the training
    assert json.loads(check_path(out).read_text())["passes"] is False
