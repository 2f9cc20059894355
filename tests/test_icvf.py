"""ICVF: loss pieces, goal sampling, a chain it must order, encoder files, the bundled ones."""

import numpy as np
import pytest
import torch

from lwail.errors import UserError
from lwail.rl.encoders import BUNDLED_ENCODERS
from lwail.rl.icvf import (
    GoalSampler,
    ICVFConfig,
    Phi,
    expectile_loss,
    load_encoder,
    save_encoder,
    train_icvf,
)
from lwail.tasks import get_task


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
    import lwail.rl.encoders as encoders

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
    assert err.count("\n") == 0 and "300000 steps" in err
    assert "`lwail icvf train hopper --steps 300000`" in err


@pytest.mark.parametrize(
    ("name", "steps"), [("hopper", 300_000), ("halfcheetah", 600_000), ("walker2d", 400_000)]
)
def test_the_paper_budget_of_icvf_is_the_authors_per_task(name, steps):
    from lwail.config import LWAILConfig, scaled
    from lwail.rl.encoders import icvf_steps

    assert icvf_steps(LWAILConfig(task=name), get_task(name)) == steps
    assert icvf_steps(scaled(LWAILConfig(task=name), "quick"), get_task(name)) == 20_000


@pytest.mark.parametrize("name", ["hopper", "halfcheetah", "walker2d", "ant"])
def test_the_bundled_encoders_load_and_say_how_they_were_made(name):
    path = BUNDLED_ENCODERS / f"{name}-icvf.pt"  # the module's own, not the tests' stand-in
    task = get_task(name)
    phi = load_encoder(path, task.obs_dim)
    assert phi(torch.zeros(2, task.obs_dim)).shape == (2, 256)
    meta = torch.load(path, weights_only=True)["metadata"]
    assert meta["task"] == name and meta["dataset"].startswith(f"lwail/{name}/random-")
    assert meta["steps"] >= 20_000 and meta["final_loss"] is not None
