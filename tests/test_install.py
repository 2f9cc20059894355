"""The install: the lock pins every declared dependency within its range, and a core without
`imitation` (a plain `pip install .`) still lists that library's methods and says in one line
how to install it."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from baselines.imitation_optional import IMITATION_METHODS, INSTALL_IMITATION
from lwail.experiments.registry import all_methods

REPO = Path(__file__).resolve().parents[1]


def test_the_lock_pins_every_declared_dependency_within_its_range():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    declared = [*project["dependencies"], *project["optional-dependencies"]["dev"]]
    pinned = {}
    for line in (REPO / "requirements.lock").read_text().splitlines():
        if "==" in line and not line.lstrip().startswith("#"):
            name, version = line.split("==")
            pinned[canonicalize_name(name)] = version.strip()
    for requirement in map(Requirement, declared):
        version = pinned.get(canonicalize_name(requirement.name))
        assert version is not None, f"{requirement.name} is not in requirements.lock: make lock"
        assert requirement.specifier.contains(version, prereleases=True), (requirement, version)


WITHOUT_IMITATION = """
import sys

sys.modules["imitation"] = None  # importing it now raises ModuleNotFoundError, as if not installed
from lwail.cli import main

print("exit", main(["methods"]), flush=True)
print("exit", main(["train", "bc", "--task", "hopper", "--scale", "smoke", "--out", sys.argv[1]]))
"""


def test_without_imitation_its_methods_are_listed_and_say_how_to_install_it(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-c", WITHOUT_IMITATION, str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = done.stdout.splitlines()
    assert done.returncode == 0 and lines[-2:] == ["exit 0", "exit 2"], done.stdout + done.stderr
    listed = dict(line.split(maxsplit=1) for line in lines[:-2])
    # every method, described as with imitation installed (this process has it)
    assert listed.keys() == all_methods().keys()
    for name, method in all_methods().items():
        assert listed[name].startswith(method.description), name
    assert set(IMITATION_METHODS) <= set(listed)
    errors = [line for line in done.stderr.splitlines() if line.startswith("lwail: error:")]
    assert errors == [
        f"lwail: error: bc needs the imitation library, not installed here: {INSTALL_IMITATION} "
        "(without its dependencies: it pins older gymnasium and SB3, yet runs on lwail's)"
    ]
    assert not out.exists()
