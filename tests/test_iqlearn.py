"""IQ-Learn (baselines/iqlearn.py), written from its paper and release: its loss by hand, the
release's per-task values, the squashed Gaussian actor, and what its smoke runs record."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import torch
from helpers import smoke_config

from baselines.iqlearn import SquashedGaussianActor, iq_loss, resolve
from lwail.experiments.registry import get_method
from lwail.methods import run_method
from lwail.tasks import get_task


def test_iq_loss_equals_a_hand_computation():
    t = lambda *x: torch.tensor(x)  # noqa: E731
    args = dict(
        q_expert=t(1.0, 2.0),
        q_policy=t(0.5, -1.0),
        v_expert=t(3.0, 1.0),
        v_agent=t(2.0, 0.0),
        y_expert=t(0.5, 1.0),
        y_agent=t(1.0, 1.0),
        gamma=0.9,
        chi2_alpha=0.5,
    )
    # -E_E[Q - y] = -(0.5 + 1) / 2; chi^2: (0.25 + 1 + 0.25 + 4) / 4 / (4 * 0.5)
    softq, chi2 = -0.75, 0.6875
    loss, info = iq_loss(**args, value_loss="v0")  # (1 - gamma) E_E[V] = 0.1 * 2
    assert loss.item() == pytest.approx(softq + 0.2 + chi2)
    assert info["iq/chi2_loss"] == pytest.approx(chi2)
    loss, _ = iq_loss(**args, value_loss="value")  # E[V - y] = (2.5 + 0 + 1 - 1) / 4
    assert loss.item() == pytest.approx(softq + 0.625 + chi2)


def test_iqlearn_takes_the_releases_per_task_values_unless_set():
    method = get_method("iqlearn")
    ant = resolve(method.config(task="ant"), get_task("ant"))
    assert ant.value_loss == "value" and ant.temperature == 1e-3
    walker = resolve(method.config(task="walker2d", temperature=0.1), get_task("walker2d"))
    assert walker.value_loss == "v0" and walker.temperature == 0.1


def test_squashed_gaussian_log_prob_matches_torch_distributions():
    torch.manual_seed(0)
    actor = SquashedGaussianActor(5, 3, (16, 16), max_action=1.0, log_std_bounds=(-5.0, 2.0))
    obs = torch.randn(64, 5)
    actions, log_prob = actor.sample(obs, torch.Generator().manual_seed(0))
    mu, log_std = actor(obs)
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Normal(mu, log_std.exp()),
        [torch.distributions.TanhTransform(cache_size=1)],
    )
    u = torch.atanh(actions.clamp(-1 + 1e-6, 1 - 1e-6))
    expected = dist.log_prob(torch.tanh(u)).sum(-1)
    torch.testing.assert_close(log_prob, expected, rtol=1e-3, atol=1e-3)
    assert actions.abs().max() < 1.0 and log_std.min() >= -5.0 and log_std.max() <= 2.0


@pytest.mark.parametrize("name", ["iqlearn", "iqlearn-icvf"])
def test_smoke_run_logs_its_losses_and_takes_hoppers_values(smoke_run, name):
    out = smoke_run(name)
    train = pd.read_csv(out / "train.csv")
    assert "iq/loss" in train and "actor/loss" in train
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["value_loss"] == "v0" and saved["temperature"] == 0.01  # hopper's


def test_subsampled_state_only_variant_runs(tmp_path, hopper_expert):
    """Table 6's subsampled demonstrations (fewer pairs than a batch), and the expert's states
    only, through the data layer's `subsample`."""
    config = smoke_config(
        "iqlearn", subsample=10, total_steps=1000, eval_every=1000, expert_actions=False
    )
    out = run_method(get_method("iqlearn"), config, tmp_path / "iqlearn", progress=False)
    assert json.loads((out / "status.json").read_text())["status"] == "complete"
