"""Table 5's encoders: PW-DICE and CURL really train, really get used; `none` is raw states."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from lwail.data.demonstrations import transitions
from lwail.data.random import collect_random
from lwail.experiments.registry import get_method
from lwail.rl.contrastive import CURLConfig, CURLEncoder, PWDICEConfig, pwdice_loss, train_pwdice
from lwail.tasks import get_task


@pytest.fixture(scope="module")
def hopper_random() -> tuple[np.ndarray, np.ndarray]:
    data = transitions(collect_random(get_task("hopper"), 6000, seed=3))
    return data.observations, data.next_observations


def test_pwdice_trains_and_tells_next_states_apart(hopper_random):
    obs, next_obs = hopper_random
    # Held-out pairs three steps apart: with consecutive ones, s'_{t-1} is s_t itself and would
    # (rightly) outscore s'_t as the "next state" of s_t.
    train, held_out = slice(0, 5000), slice(5000, 6000, 3)
    config = PWDICEConfig(batch_size=500, epochs=8)
    torch.manual_seed(0)
    encoder, log = train_pwdice(obs[train], next_obs[train], config, progress=False)
    assert log[-1]["pwdice/loss"] < log[0]["pwdice/loss"] - 0.5
    with torch.no_grad():
        _, accuracy = pwdice_loss(
            encoder, torch.as_tensor(obs[held_out]), torch.as_tensor(next_obs[held_out]), 0.1
        )
    assert accuracy > 0.2  # chance is 1 / 334
    assert not any(p.requires_grad for p in encoder.parameters())


def test_pwdice_pretraining_stopped_after_an_epoch_resumes_to_the_same_encoder(
    hopper_random, tmp_path, capsys
):
    obs, next_obs = hopper_random[0][:2000], hopper_random[1][:2000]
    config = PWDICEConfig(batch_size=500, epochs=3)
    straight, straight_log = train_pwdice(obs, next_obs, config, progress=False)
    checkpoint = tmp_path / "pwdice.partial.pt"
    first = PWDICEConfig(batch_size=500, epochs=1)
    train_pwdice(obs, next_obs, first, progress=False, checkpoint=checkpoint)
    state = torch.load(checkpoint, weights_only=True)
    # The stop: a checkpoint of epoch 1 under the full run's config, as a killed run leaves it.
    state["identity"]["config"]["epochs"] = 3
    torch.save(state, checkpoint)
    resumed, resumed_log = train_pwdice(
        obs, next_obs, config, progress=False, checkpoint=checkpoint
    )
    assert "resuming PW-DICE pretraining after epoch 1" in capsys.readouterr().out
    assert [e["epoch"] for e in resumed_log] == [1, 2, 3]
    assert [e["pwdice/loss"] for e in resumed_log] == [e["pwdice/loss"] for e in straight_log]
    for a, b in zip(straight.state_dict().values(), resumed.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    other = PWDICEConfig(batch_size=250, epochs=3)  # another config starts afresh
    _, other_log = train_pwdice(obs, next_obs, other, progress=False, checkpoint=checkpoint)
    assert "resuming" not in capsys.readouterr().out
    assert other_log[0]["pwdice/loss"] != straight_log[0]["pwdice/loss"]


def test_curl_steps_its_parameters_and_its_loss_falls(hopper_random):
    obs = torch.as_tensor(hopper_random[0])
    torch.manual_seed(0)
    curl = CURLEncoder(11, CURLConfig())
    generator = torch.Generator().manual_seed(0)
    before = [p.detach().clone() for p in curl.phi.parameters()]
    stats = [curl.auxiliary_update(obs[i * 80 : i * 80 + 256], generator) for i in range(60)]
    assert stats[-1]["curl/loss"] < stats[0]["curl/loss"]
    assert all(not torch.equal(a, b) for a, b in zip(before, curl.phi.parameters(), strict=True))
    with torch.no_grad():
        _, accuracy = curl.curl_loss(obs[5000:6000:4], generator)
    assert accuracy > 0.1  # chance is 1 / 250


@pytest.mark.parametrize("name", ["lwail-pwdice", "lwail-curl", "lwail-noemb"])
def test_each_embedding_variants_smoke_run_scores_pseudo_rewards_in_0_1(smoke_run, name):
    curve = pd.read_csv(smoke_run(name) / "curve.csv")
    assert curve["pseudo_reward"].between(0, 1).all()


def test_curl_trains_its_encoder_during_rl(smoke_run):
    # the test fails if CURL's weights stay fixed during RL
    train = pd.read_csv(smoke_run("lwail-curl") / "train.csv")
    assert train["curl/weight_change"].dropna().iloc[-1] > 0
    assert train["curl/loss"].notna().any()


def test_variants_differ_only_in_the_encoder():
    base = get_method("lwail").config("paper")
    for name, encoder in (
        ("lwail-pwdice", "pwdice"),
        ("lwail-curl", "curl"),
        ("lwail-noemb", "none"),
    ):
        config = get_method(name).config("paper")
        assert config.encoder == encoder
        assert config == type(base)(**{**base.__dict__, "encoder": encoder})
