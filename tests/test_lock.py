"""`make setup` resolves every pin wherever PyPI and PyTorch's wheel index are
reachable, read from the lock and the Makefile themselves (this machine reaches neither index
the way a user's does, so nothing here asks one)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

REPO = Path(__file__).resolve().parents[1]


LOCK = REPO / "requirements.lock"
PYTORCH_INDEX = "https://download.pytorch.org/whl/"


def lock_pins() -> dict[str, Version]:
    """The lock's pins, each checked to be one exact version of a named package."""
    pins = {}
    for line in LOCK.read_text().splitlines():
        text = line.partition("#")[0].strip()
        if not text:
            continue
        # an option line (--index-url, --find-links) would name a source besides PyPI
        assert not text.startswith("-"), f"the lock names a source: {text}"
        requirement = Requirement(text)
        (specifier,) = requirement.specifier
        assert requirement.url is None and specifier.operator == "==", text
        pins[canonicalize_name(requirement.name)] = Version(specifier.version)
    return pins


def test_every_pin_is_a_release_pypi_can_serve():
    pins = lock_pins()
    assert len(pins) > 50 and "torch" in pins
    # PyPI holds no local versions (2.13.0+cpu): such a pin resolves only from an index that
    # the lock would have to name, and it names none
    local = [f"{name}=={version}" for name, version in pins.items() if version.local]
    assert not local


@pytest.mark.parametrize("build", ["cpu", "cu126"])
def test_setup_installs_torchs_build_from_pytorchs_index_before_the_lock(build):
    # the Makefile's default index, whatever this machine's CI sets (.ci/run empties it)
    env = {key: value for key, value in os.environ.items() if key != "TORCH_INDEX"}
    dry_run = subprocess.run(
        ["make", "-n", "-B", "setup", f"TORCH={build}"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    commands = dry_run.stdout.splitlines()
    torch_step = next(i for i, c in enumerate(commands) if "--index-url" in c)
    lock_step = next(i for i, c in enumerate(commands) if "-r requirements.lock" in c)
    assert torch_step < lock_step
    pin = f"torch=={lock_pins()['torch']}"
    assert f"--index-url {PYTORCH_INDEX}{build} " in commands[torch_step]
    assert pin in commands[torch_step] and "--no-deps" in commands[torch_step]
