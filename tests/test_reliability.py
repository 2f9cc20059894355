"""A diverging run stops with its reason recorded; results are written atomically."""

from __future__ import annotations

import json
import os
import stat

import pytest

from lwail.config import OffPolicyConfig, scaled
from lwail.errors import RunFailed
from lwail.io import atomic_path, write_json
from lwail.methods import Method, run_method
from lwail.rl.rewards import EnvReward
from lwail.runs import read_status
from lwail.training.loop import train_off_policy


class DivergingReward(EnvReward):
    """The env's reward, but its "critic" reports a NaN loss at step 300."""

    def after_step(self, step, buffer):
        return {"critic/loss": float("nan")} if step == 300 else {}


def test_a_nan_loss_stops_the_run_and_records_why(tmp_path):
    method = Method(
        "diverging",
        OffPolicyConfig,
        lambda config, run, progress: train_off_policy(config, DivergingReward(), run, progress),
        "test method",
    )
    config = scaled(OffPolicyConfig(), "smoke")
    with pytest.raises(RunFailed, match=r"; status failed; log at .*error\.log"):
        run_method(method, config, tmp_path / "run", progress=False)
    status = read_status(tmp_path / "run")
    assert status["status"] == "failed"
    assert status["reason"] == "run diverged at step 300: critic/loss is nan (critic update)"
    assert (tmp_path / "run" / "curve.csv").read_text().startswith("step,")


def test_a_failed_write_leaves_the_previous_file_whole(tmp_path):
    path = tmp_path / "summary.json"
    write_json(path, {"runs": 1})
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text('{"runs": 2, "trunc')
        raise RuntimeError("killed mid-write")
    assert json.loads(path.read_text()) == {"runs": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_an_atomic_write_gets_the_mode_the_umask_gives_new_files(tmp_path, umask):
    before = os.umask(umask)
    try:
        write_json(tmp_path / "summary.json", {"runs": 1})
        (tmp_path / "plain.txt").write_text("x")
    finally:
        os.umask(before)
    mode = stat.S_IMODE((tmp_path / "summary.json").stat().st_mode)
    assert mode == stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode) == 0o666 & ~umask
