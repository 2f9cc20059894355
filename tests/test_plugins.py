"""Methods and tasks from a user's own package, through the `lwail.methods` and `lwail.tasks`
entry points: listed by the CLI and found by the Ray workers of `lwail suite run`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

PLUGIN = '''
"""A user's package: one method and one task, declared as entry points."""
import dataclasses

from lwail.config import RunConfig
from lwail.methods import Method
from lwail.tasks import TASKS


def train(config, run, progress):
    run.begin()
    run.log_eval({"step": 0, "return": 1.0, "normalized_score": 42.0})
    run.log_eval({"step": config.total_steps, "return": 2.0, "normalized_score": 43.0})
    run.finish(final_return=2.0, final_normalized_score=43.0, steps=config.total_steps)


METHOD = Method("plugin-method", RunConfig, train, "a method from the user's package")
TASK = dataclasses.replace(TASKS["hopper"], name="plugin-hopper")
'''

ENTRY_POINTS = """[lwail.methods]
plugin = lwail_plugin:METHOD

[lwail.tasks]
plugin = lwail_plugin:TASK
"""


@pytest.fixture
def plugin_path(tmp_path: Path) -> Path:
    """A folder that, on the Python path, is an installed package declaring the entry points
    (its dist-info is what `pip install` would write)."""
    site = tmp_path / "site"
    (site / "lwail_plugin").mkdir(parents=True)
    (site / "lwail_plugin" / "__init__.py").write_text(PLUGIN)
    info = site / "lwail_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: lwail-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    return site


def lwail(site: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-m", "lwail", *args], env=env, capture_output=True, text=True
    )


def test_a_plugins_method_and_task_are_listed(plugin_path):
    methods = lwail(plugin_path, "methods")
    assert methods.returncode == 0, methods.stderr
    assert "plugin-method   a method from the user's package" in methods.stdout
    assert "lwail " in methods.stdout  # the project's own stay
    tasks = lwail(plugin_path, "envs")
    assert tasks.returncode == 0, tasks.stderr
    assert "plugin-hopper" in tasks.stdout


@pytest.mark.slow
def test_a_plugins_method_runs_on_its_task_through_the_ray_runner(plugin_path, tmp_path):
    suite = tmp_path / "plugin.toml"
    suite.write_text(
        'name = "plugin"\ntitle = "t"\ntasks = ["plugin-hopper"]\nseeds = "0"\nscale = "smoke"\n'
        '[[rows]]\nlabel = "Plugin"\nmethod = "plugin-method"\n'
    )
    out = tmp_path / "results"
    ran = lwail(plugin_path, "suite", "run", str(suite), "--out", str(out), "--num-cpus", "1")
    assert ran.returncode == 0, ran.stdout[-2000:] + ran.stderr[-2000:]
    (run,) = (path.parent for path in out.rglob("status.json"))
    assert run.relative_to(out).parts[-2:] == ("plugin-hopper", "seed0")
    status = json.loads((run / "status.json").read_text())
    assert status["status"] == "complete" and status["final_normalized_score"] == 43.0
    # the run was a Ray trial: a worker process, which found the method by its entry point
    assert json.loads((run / "config.json").read_text())["method"] == "plugin-method"


def test_an_entry_point_that_is_no_method_is_refused_in_one_line(plugin_path):
    entry_points = plugin_path / "lwail_plugin-0.1.dist-info" / "entry_points.txt"
    entry_points.write_text("[lwail.methods]\nbroken = lwail_plugin:train\n")
    listed = lwail(plugin_path, "methods")
    assert listed.returncode == 2 and listed.stdout == ""
    assert listed.stderr.splitlines() == [
        "lwail: error: entry point broken = lwail_plugin:train (lwail.methods) is not a "
        "lwail.methods.Method nor a sequence of them"
    ]
