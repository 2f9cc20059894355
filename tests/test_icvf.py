"""ICVF: loss pieces, goal sampling, a chain it must order, encoder files, the bundled ones."""

import json
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
import torch

from lwail.errors import UserError
from lwail.rl.icvf import (
    GoalSampler,
    ICVFBatch,
    ICVFConfig,
    Phi,
    expectile_loss,
    load_encoder,
    save_encoder,
)
from lwail.tasks import get_task
from lwail.training.encoders import BUNDLED_ENCODERS
from lwail.training.icvf_training import train_icvf


def test_expectile_loss_weights_by_advantage_sign():
    adv = torch.tensor([1.0, -1.0])
    diff = torch.tensor([2.0, 2.0])
    # 0.9 * 4 and 0.1 * 4, averaged
    assert torch.isclose(expectile_loss(adv, diff, 0.9), torch.tensor((3.6 + 0.4) / 2))


def test_goal_sampler_draws_from_the_right_places():
    obs = np.arange(200, dtype=np.float32)[:, None]
    ends = np.zeros(200, bool)
    ends[[99, 199]] = True  # two trajectories of 100
    sampler = GoalSampler(obs, obs + 1, ends, ICVFConfig(), np.random.default_rng(0))
    index = np.random.default_rng(1).integers(0, 200, 50000)
    goals = sampler._goals(index)
    # s itself: p 0.2, plus along-trajectory draws at a final state, plus random hits
    assert 0.19 < (goals == index).mean() < 0.225
    same_trajectory_future = (goals > index) & (goals <= sampler.final_index[index])
    # p 0.8 * 0.625 along the trajectory, plus random draws that land ahead in it (~0.075)
    assert 0.53 < same_trajectory_future.mean() < 0.61
    assert np.all(sampler.final_index[index] >= index)
    batch = sampler.sample(4096)
    assert torch.all(batch.outcome_reached[batch.outcome[:, 0] != batch.obs[:, 0]] == 0)
    assert torch.all(batch.outcome_reached[batch.outcome[:, 0] == batch.obs[:, 0]] == 1)


def test_icvf_on_a_chain_orders_values_by_distance_to_the_outcome():
    # A deterministic chain 0 -> 1 -> ... -> 7, one-hot states, many copies of the walk.
    n = 8
    eye = np.eye(n, dtype=np.float32)
    walk = np.arange(n - 1)
    obs = np.tile(eye[walk], (40, 1))
    next_obs = np.tile(eye[walk + 1], (40, 1))
    ends = np.tile(walk == n - 2, 40)
    config = ICVFConfig(hidden=(64, 64), lr=1e-3, batch_size=128, tau=0.01)
    model, log = train_icvf(obs, next_obs, ends, 3000, config, seed=0, progress=False)
    goal = torch.as_tensor(eye[[n - 2]]).repeat(n - 2, 1)
    states = torch.as_tensor(eye[: n - 2])
    with torch.no_grad():  # the ensemble-mean V(s, s+, z)
        values = model.values(states, goal, goal).mean(0).numpy()
    # closer to the outcome state -> higher value
    assert np.all(np.diff(values) > 0), values
    assert log[-1]["icvf/loss"] < log[0]["icvf/loss"] * 2


def test_encoder_round_trip_and_the_authors_format(tmp_path):
    phi = Phi(11)
    save_encoder(phi, tmp_path / "ours.pt", {"task": "hopper"})
    loaded = load_encoder(tmp_path / "ours.pt", obs_dim=11)
    x = torch.randn(5, 11)
    assert torch.allclose(loaded(x), phi(x))
    # the release's format: a bare state dict with net.0.* and net.2.*
    torch.save(phi.state_dict(), tmp_path / "release.pt")
    assert set(phi.state_dict()) == {"net.0.weight", "net.0.bias", "net.2.weight", "net.2.bias"}
    assert torch.allclose(load_encoder(tmp_path / "release.pt", 11)(x), phi(x))
    assert not any(p.requires_grad for p in loaded.parameters())


def test_encoder_of_the_wrong_size_is_refused(tmp_path):
    save_encoder(Phi(17), tmp_path / "walker.pt", {})
    with pytest.raises(UserError, match="17-dim observations but the task has 11"):
        load_encoder(tmp_path / "walker.pt", obs_dim=11)


def test_corrupt_or_foreign_encoder_files_are_refused(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(UserError, match="cannot read encoder"):
        load_encoder(tmp_path / "junk.pt")
    torch.save({"weight": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(UserError, match="Linear-GELU-Linear-GELU"):
        load_encoder(tmp_path / "other.pt")
    with pytest.raises(UserError, match="does not exist"):
        load_encoder(tmp_path / "missing.pt")


def test_auto_takes_a_cache_at_the_run_budget_then_a_bundled_encoder_of_that_budget(
    tmp_path, monkeypatch
):
    import lwail.training.encoders as encoders

    task, config = get_task("hopper"), ICVFConfig()
    monkeypatch.setenv("LWAIL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(encoders, "BUNDLED_ENCODERS", tmp_path / "bundled")
    cached = encoders.icvf_cache_path(task, 100, 3000, config)
    assert encoders.icvf_encoder_path(task, 100, 3000, config) == cached  # nothing: train here
    made = {"steps": 100, "dataset": "lwail/hopper/random-n3000-s0-v0"}
    save_encoder(Phi(11), tmp_path / "bundled" / "hopper-icvf.pt", made)
    assert encoders.icvf_encoder_path(task, 100, 3000, config).parent == tmp_path / "bundled"
    # A bundled phi of another budget or other data never stands in for the run's.
    assert encoders.icvf_encoder_path(task, 200, 3000, config).parent != tmp_path / "bundled"
    assert encoders.icvf_encoder_path(task, 100, 5000, config).parent != tmp_path / "bundled"
    save_encoder(Phi(11), cached, {})
    assert encoders.icvf_encoder_path(task, 100, 3000, config) == cached


def test_paper_scale_without_a_paper_budget_encoder_is_refused_in_one_line(
    tmp_path, capsys, hopper_expert
):
    from lwail.cli import main

    out = tmp_path / "run"
    code = main(["train", "lwail", "--task", "hopper", "--scale", "paper", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists()
    assert err.count("\n") == 0 and "200000 steps" in err
    assert "`lwail icvf train hopper --steps 200000`" in err


@pytest.mark.parametrize("name", ["hopper", "halfcheetah", "walker2d", "maze2d-medium-dense"])
def test_paper_and_quick_scale_take_the_authors_200k_step_icvf(name):
    from lwail.config import LWAILConfig, scaled
    from lwail.training.encoders import icvf_steps

    assert icvf_steps(LWAILConfig(task=name), get_task(name)) == 200_000
    assert icvf_steps(scaled(LWAILConfig(task=name), "quick"), get_task(name)) == 200_000


@pytest.mark.parametrize("name", ["hopper", "halfcheetah", "walker2d", "ant"])
def test_the_bundled_encoders_load_and_say_how_they_were_made(name):
    path = BUNDLED_ENCODERS / f"{name}-icvf.pt"  # the module's own, not the tests' stand-in
    task = get_task(name)
    phi = load_encoder(path, task.obs_dim)
    assert phi(torch.zeros(2, task.obs_dim)).shape == (2, 256)
    meta = torch.load(path, weights_only=True)["metadata"]
    assert meta["task"] == name and meta["dataset"].startswith(f"lwail/{name}/random-")
    assert meta["steps"] >= 20_000 and meta["final_loss"] is not None


def test_the_stacked_ensemble_equals_the_reference_over_100_steps():
    """lwail.fast.stacked_icvf against lwail.rl.icvf, the same batches, in float64 so that only a
    difference in the computation (not float32 rounding, which training amplifies) shows."""
    from lwail.fast.stacked_icvf import StackedICVF
    from lwail.rl.icvf import ICVF

    rng = np.random.default_rng(0)
    obs = rng.standard_normal((2000, 11))
    ends = np.zeros(2000, bool)
    ends[99::100] = True
    config = ICVFConfig(hidden=(64, 64))
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        torch.manual_seed(0)
        reference = ICVF(11, config)
        stacked = StackedICVF(reference)  # a copy of the same initial weights
        sampler = GoalSampler(obs, obs[::-1].copy(), ends, config, np.random.default_rng(0))
        for _ in range(100):
            drawn = sampler.sample(config.batch_size)  # float32, as training draws it
            batch = ICVFBatch(**{f.name: getattr(drawn, f.name).double() for f in fields(drawn)})
            ours = stacked.update(batch)
            theirs = reference.update(batch)
            for key, value in theirs.items():
                assert abs(ours[key].item() - value.item()) <= 1e-6 * max(1.0, abs(value.item()))
        x = torch.as_tensor(obs[:64])
        assert torch.allclose(stacked.phi()(x), reference.phi(x), atol=1e-9)
    finally:
        torch.set_default_dtype(previous)


TRAIN_SCRIPT = """
import sys
from pathlib import Path
import torch
from lwail.training.encoders import train_task_encoder
from lwail.rl.icvf import ICVFConfig
from lwail.tasks import get_task
torch.set_num_threads(1)
train_task_encoder(get_task("hopper"), 400, 3000, ICVFConfig(hidden=(32, 32)), Path(sys.argv[1]),
                   progress=False, checkpoint_every=50)
"""


def test_icvf_training_killed_and_resumed_equals_an_uninterrupted_one_bit_for_bit(tmp_path):
    """kill -9 mid-training, then the same call: the saved phi is the uninterrupted one's."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from lwail.training.encoders import checkpoint_path

    def train(out: Path) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-c", TRAIN_SCRIPT, str(out)], env=os.environ)

    whole, resumed = tmp_path / "whole.pt", tmp_path / "resumed.pt"
    assert train(whole).wait(timeout=600) == 0
    process = train(resumed)
    checkpoint, deadline = checkpoint_path(resumed), time.time() + 600
    while time.time() < deadline and not (
        checkpoint.is_file() and torch.load(checkpoint, weights_only=True)["step"] >= 150
    ):
        assert process.poll() is None, "training ended before it could be interrupted"
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not resumed.exists() and checkpoint.is_file()
    assert train(resumed).wait(timeout=600) == 0
    ours = torch.load(resumed, weights_only=True)
    theirs = torch.load(whole, weights_only=True)
    assert ours["state_dict"].keys() == theirs["state_dict"].keys()
    for key, value in theirs["state_dict"].items():
        assert torch.equal(ours["state_dict"][key], value), key
    assert [row["icvf/loss"] for row in ours["metadata"]["log"]] == [
        row["icvf/loss"] for row in theirs["metadata"]["log"]
    ]
    assert not checkpoint.exists()  # removed once phi is saved


def test_a_checkpoint_of_other_data_is_refused(tmp_path):
    obs = np.random.default_rng(0).standard_normal((500, 4)).astype(np.float32)
    ends = np.zeros(500, bool)
    config, checkpoint = ICVFConfig(hidden=(16, 16)), tmp_path / "phi.checkpoint.pt"
    train_icvf(
        obs, obs, ends, 60, config, progress=False, checkpoint=checkpoint, checkpoint_every=20
    )
    assert checkpoint.is_file()
    with pytest.raises(UserError, match="checkpoint of another ICVF"):
        train_icvf(obs + 1, obs, ends, 60, config, progress=False, checkpoint=checkpoint)


@pytest.fixture(scope="module")
def untrained_hopper_phi(tmp_path_factory, hopper_expert) -> Path:
    """An untrained phi (an ICVF's init, seed 0) and its check, on the smoke-size random data."""
    from lwail.cli import main
    from lwail.data.random import random_dataset
    from lwail.training.encoder_check import untrained_phi

    random_dataset(get_task("hopper"), size=3000)
    path = tmp_path_factory.mktemp("untrained") / "phi.pt"
    save_encoder(untrained_phi(11, (256, 256)), path, {"task": "hopper", "steps": 0})
    assert main(["icvf", "check", str(path), "--task", "hopper", "--dataset-size", "3000"]) == 1
    return path


def test_the_check_calls_an_untrained_phi_untrained_and_writes_its_numbers(
    untrained_hopper_phi, capsys
):
    from lwail.training.encoders import check_path

    record = json.loads(check_path(untrained_hopper_phi).read_text())
    assert record["passes"] is False
    assert record["numbers"]["cka_to_init"] == pytest.approx(1.0)
    assert "cka_to_init < 0.45" in record["failed"]
    assert record["expert_dataset"] == "lwail/hopper/expert-v0"  # the reward probe ran
    assert 0 < record["numbers"]["reward_saturated"] < 1


def test_verdict_needs_every_measured_threshold():
    from lwail.training.encoder_check import verdict

    trained = {"cka_to_init": 0.1, "step_over_raw": 0.4, "saturated_over_expert": 0.9}
    assert verdict(trained) == (True, [])  # the probe is reported, not judged
    assert verdict({**trained, "step_over_raw": 0.9}) == (False, ["step_over_raw < 0.875"])
    assert verdict({**trained, "cka_to_init": 0.8, "step_over_raw": 0.9}) == (
        False,
        ["cka_to_init < 0.45", "step_over_raw < 0.875"],
    )


def test_lwail_refuses_an_untrained_encoder_at_quick_scale_in_one_line(
    untrained_hopper_phi, tmp_path, capsys
):
    from lwail.cli import main

    out = tmp_path / "run"
    argv = ["train", "lwail", "--scale", "quick", "--encoder", str(untrained_hopper_phi)]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "is not a trained embedding" in err
    assert "--allow-untrained-encoder" in err and not out.exists()


def test_a_run_on_an_encoder_records_its_check(untrained_hopper_phi, hopper_expert):
    from helpers import smoke_config

    from lwail.methods import recorded_config

    config = replace(smoke_config("lwail"), encoder=str(untrained_hopper_phi))
    check = recorded_config(config)["encoder_check"]  # smoke scale: recorded, not required
    assert check["passes"] is False and check["numbers"]["cka_to_init"] == pytest.approx(1.0)
