"""The wheel as a user installs it: built from the clone's files, installed into a fresh venv in a
temporary folder, and run from a working directory outside the repository.

The venv borrows this environment's dependencies (a .pth line to its site-packages) rather than
installing torch and the rest again: what is tested is the package, that it finds what it ships
through importlib.resources and writes only into the working directory.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(command: list[str], cwd: Path, env: dict[str, str]) -> str:
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def _files(folder: Path) -> dict[str, int]:
    """Every file under `folder` but bytecode, with its modification time."""
    return {
        str(path.relative_to(folder)): path.stat().st_mtime_ns
        for path in folder.rglob("*")
        if path.is_file() and "__pycache__" not in path.parts
    }


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_repository(tmp_path: Path) -> None:
    tracked = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "lwail", "baselines", "pyproject.toml"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    source = tmp_path / "source"  # a copy: setuptools builds in the tree it is given
    for name in tracked:
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        (source / name).write_bytes((REPO / name).read_bytes())
    env = {k: v for k, v in os.environ.items() if k not in ("LWAIL_CACHE", "PYTHONPATH")}
    pip = [sys.executable, "-m", "pip"]
    _run(
        [*pip, "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", "dist", "./source"],
        tmp_path,
        env,
    )
    (wheel,) = (tmp_path / "dist").glob("lwail-*.whl")
    shipped = zipfile.ZipFile(wheel).namelist()
    for name in (
        "lwail/suites/table5.toml",
        "lwail/report/paper/table5.csv",
        "lwail/bundled/experts/hopper-td3.pt",
        "lwail/bundled/encoders/hopper-icvf.pt",
    ):
        assert name in shipped
    assert not [name for name in shipped if name.endswith(".checkpoint.pt")]

    venv = tmp_path / "venv"
    subprocess.run(
        [str(Path(sys.base_prefix, "bin", "python3")), "-m", "venv", "--without-pip", str(venv)],
        check=True,
    )
    python = venv / "bin" / "python"
    purelib = Path(
        _run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            tmp_path,
            env,
        ).strip()
    )
    (purelib / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run(
        [*pip, "--python", str(python), "install", "-q", "--no-deps", "--no-index", str(wheel)],
        tmp_path,
        env,
    )
    package = purelib / "lwail"
    before = _files(package)

    work = tmp_path / "work"
    work.mkdir()
    env["MINARI_DATASETS_PATH"] = str(work / ".cache" / "minari")
    lwail = str(venv / "bin" / "lwail")
    where = _run([str(python), "-c", "import lwail; print(lwail.__file__)"], work, env)
    assert Path(where.strip()).is_relative_to(package)
    assert "table5" in _run([lwail, "suite", "list"], work, env)
    _run([lwail, "train", "td3", "--task", "hopper", "--scale", "smoke"], work, env)
    assert (work / "results/smoke/td3/hopper/seed0/curve.csv").is_file()
    _run([lwail, "report", "--results", "results", "--out", "report"], work, env)
    assert (work / "report" / "REPORT.pdf").is_file()
    assert _files(package) == before  # nothing written into the installed package
