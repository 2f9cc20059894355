"""LWAIL end to end at smoke scale, its determinism, and the fast loop held to the reference."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import torch

from lwail.algorithm import train_reference
from lwail.experiments.registry import get_method
from lwail.methods import run_method, run_method_seeds
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.critic import CriticConfig
from lwail.rl.embedding import Identity
from lwail.rl.rewards import WassersteinReward
from lwail.rl.td3 import TD3
from lwail.tasks import get_task
from lwail.training.learner import compile_mode

CURVE_COLUMNS = {
    "step",
    "return",
    "normalized_score",
    "episode_length",
    "pseudo_reward",
    "pseudo_reward_raw",
    "true_reward_per_step",
}


def smoke_run(tmp_path, name: str, **fields):
    method = get_method("lwail")
    config = method.config("smoke", task="hopper", seed=0, **fields)
    out = run_method(method, config, tmp_path / name, progress=False)
    return pd.read_csv(out / "curve.csv"), out


@pytest.fixture(scope="module")
def first_run(tmp_path_factory, hopper_expert):
    return smoke_run(tmp_path_factory.mktemp("runs"), "first")


def test_smoke_run_writes_its_curve_config_and_status(first_run):
    curve, out = first_run
    assert set(curve.columns) >= CURVE_COLUMNS
    assert curve["step"].tolist() == [0, 500, 1000, 1500]
    assert curve["pseudo_reward"].between(0, 1).all()
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "complete"
    config = json.loads((out / "config.json").read_text())
    assert config["method"] == "lwail"
    assert config["config"]["critic"]["gp_coef"] == 10.0
    assert config["config"]["scale"] == "smoke"
    libraries = config["machine"]["libraries"]  # what the numbers depend on, besides torch
    assert libraries["gymnasium"] and libraries["mujoco"] and libraries["stable-baselines3"]
    assert config["config"]["encoder_path"].endswith(".pt")  # what `auto` resolved to
    assert config["config"]["encoder_steps"] == 100  # the smoke scale's ICVF budget
    assert config["config"]["encoder_dataset"].startswith("lwail/hopper/random-")
    assert config["config"]["expert_dataset_id"] == "lwail/hopper/expert-v0"
    expert = get_task("hopper").normalized_score(config["config"]["expert_return"])
    assert config["config"]["expert_score"] == pytest.approx(expert)  # the run's ceiling
    critic_state = torch.load(out / "critic.pt", weights_only=True)
    assert set(critic_state) == {f"net.{i}.{p}" for i in (0, 2, 4) for p in ("weight", "bias")}
    assert not (out / "heatmap.npz").exists()  # a maze2d run's alone
    train = pd.read_csv(out / "train.csv")
    assert "critic/loss" in train.columns and "td3/critic_loss" in train.columns
    assert train["critic/updates"].max() == 3  # pretraining at 500, updates at 1000 and 1500


def test_same_seed_gives_the_same_curve(tmp_path, first_run):
    again, _ = smoke_run(tmp_path, "again")
    pd.testing.assert_frame_equal(
        first_run[0].drop(columns="wall_time_s"), again.drop(columns="wall_time_s")
    )


def test_fast_loop_follows_the_reference_loop(tmp_path, first_run):
    method = get_method("lwail")
    reference = dataclasses.replace(method, train=train_reference)
    config = method.config("smoke", task="hopper", seed=0)
    out = run_method(reference, config, tmp_path / "reference", progress=False)
    expected = pd.read_csv(out / "curve.csv")
    fast = first_run[0]
    assert fast["step"].tolist() == expected["step"].tolist()
    # Cached embeddings (one transition at a time) and a batch's own round differently in the
    # last bits, and 1000 TD3 updates amplify that: equal to ~1e-3, where a real difference in
    # the rewards or the schedule shows as O(1) (the per-batch equality is tested below).
    columns = ["return", "normalized_score", "pseudo_reward"]
    np.testing.assert_allclose(fast[columns], expected[columns], rtol=1e-2, atol=1e-2)
    # the critic's schedule: the same updates at the same steps, and the same losses while
    # the pairs it sees are the same (the warm-up's, and the first TD3 actions')
    fast_critic, expected_critic = (
        pd.read_csv(folder / "train.csv").dropna(subset="critic/loss")
        for folder in (first_run[1], out)
    )
    assert fast_critic["step"].tolist() == expected_critic["step"].tolist() == [500, 1000, 1500]
    np.testing.assert_allclose(
        fast_critic["critic/loss"][:2], expected_critic["critic/loss"][:2], rtol=1e-4
    )


def test_compiled_update_follows_the_plain_run(tmp_path, first_run):
    compiled, out = smoke_run(tmp_path, "compiled", compile="on")
    assert json.loads((out / "config.json").read_text())["config"]["compile"] == "on"
    columns = ["return", "normalized_score", "pseudo_reward"]
    # as for the relabelling paths: fused kernels round differently, 1000 updates amplify it
    np.testing.assert_allclose(compiled[columns], first_run[0][columns], rtol=1e-2, atol=1e-2)


def test_matmul_precision_holds_for_the_run_only(tmp_path, monkeypatch, hopper_expert):
    precisions = []
    plain_update = TD3.update

    def update(self, batch):
        precisions.append(torch.get_float32_matmul_precision())
        return plain_update(self, batch)

    monkeypatch.setattr(TD3, "update", update)
    curve, out = smoke_run(tmp_path, "medium", matmul_precision="medium")
    assert set(precisions) == {"medium"} and len(precisions) == 1001
    assert torch.get_float32_matmul_precision() == "highest"  # restored after the run
    assert json.loads((out / "config.json").read_text())["config"]["matmul_precision"] == "medium"
    assert np.isfinite(curve["return"]).all()


def test_compile_auto_compiles_long_runs_only(monkeypatch):
    method = get_method("lwail")
    paper, smoke = method.config("paper"), method.config("smoke")
    assert compile_mode(paper) == "default"
    assert compile_mode(smoke) is None
    assert compile_mode(dataclasses.replace(paper, compile="off")) is None
    assert compile_mode(dataclasses.replace(smoke, compile="on")) == "default"
    assert compile_mode(dataclasses.replace(paper, device="cuda")) == "reduce-overhead"
    assert compile_mode(dataclasses.replace(smoke, device="cuda")) is None
    assert compile_mode(dataclasses.replace(smoke, device="cuda", compile="on")) == (
        "reduce-overhead"
    )
    # on CPU, torch.compile builds C++: without a compiler 'auto' stays eager
    monkeypatch.setenv("CXX", "no-such-compiler")
    assert compile_mode(paper) is None
    assert compile_mode(dataclasses.replace(paper, device="cuda")) == "reduce-overhead"


def make_reward(expert_shift: float = 1.0) -> tuple[WassersteinReward, ReplayBuffer]:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    expert = rng.normal(expert_shift, 1.0, (100, 3)).astype(np.float32)
    reward = WassersteinReward(
        encoder=Identity(3),
        config=CriticConfig(update_every=50, pretrain_steps=5, update_steps=5),
        expert_obs=expert,
        expert_next_obs=expert + 0.1,
        learning_starts=50,
        device="cpu",
        generator=torch.Generator().manual_seed(0),
    )
    buffer = ReplayBuffer(3, 1, 200, "cpu")
    for _ in range(100):
        obs = rng.normal(0, 1, 3)
        buffer.add(obs, np.zeros(1), 0.0, obs + 0.1, False)
    return reward, buffer


def test_a_critic_update_changes_every_stored_pairs_reward():
    reward, buffer = make_reward()
    pairs = buffer.obs[: buffer.size], buffer.next_obs[: buffer.size]
    before = reward.pair_rewards(*pairs)
    assert reward.after_step(50, buffer)  # the pretraining update runs at learning_starts
    assert torch.all(reward.pair_rewards(*pairs) != before)


def test_critic_schedule_updates_only_on_its_steps():
    reward, buffer = make_reward()
    ran = [step for step in range(1, 201) if reward.after_step(step, buffer)]
    assert ran == [50, 100, 150, 200]


def test_scales_change_budgets_not_the_algorithm():
    from lwail.config import scale_budgets, with_overrides

    method = get_method("lwail")
    paper, quick = method.config("paper"), method.config("quick")
    assert paper.total_steps == 1_000_000 and quick.total_steps < paper.total_steps

    def field(config, key):
        for name in key.split("."):
            config = getattr(config, name)
        return config

    # putting back the paper's value of every field the quick scale sets gives the paper config
    budgets = scale_budgets(paper, "quick")
    restored = with_overrides(quick, {k: field(paper, k) for k in budgets} | {"scale": "paper"})
    assert restored == paper
    assert set(budgets) <= {"total_steps", "icvf_steps", "pwdice.epochs"}


@pytest.mark.parametrize("key", ["critic.lr_typo", "total_step", "td3.gamma.x"])
def test_an_unknown_config_key_is_refused_naming_the_fields(key):
    from lwail.errors import UserError

    with pytest.raises(UserError, match=r"has no field .*; its fields: |is a value, not a section"):
        get_method("lwail").config("quick", **{key: 1})


def test_seeds_batched_in_one_process_follow_their_separate_runs(tmp_path, first_run):
    method = get_method("lwail")
    configs = [method.config("smoke", task="hopper", seed=s) for s in (0, 1)]
    outs = run_method_seeds(method, configs, [tmp_path / "s0", tmp_path / "s1"], progress=False)
    curves = [pd.read_csv(out / "curve.csv") for out in outs]
    alone = first_run[0]
    assert list(curves[0].columns) == list(alone.columns)
    # Until TD3's first update (learning_starts = 500 at smoke scale) seed 0 is its separate run
    # exactly: same env, noise, data, critic pretraining. After it, the stacked matmuls round
    # differently in the last bits, which RL amplifies (tests/test_td3.py checks the update).
    before = alone["step"] <= configs[0].learning_starts
    columns = ["return", "normalized_score", "pseudo_reward", "pseudo_reward_raw"]
    pd.testing.assert_frame_equal(curves[0][before][columns], alone[before][columns])
    train = [pd.read_csv(out / "train.csv") for out in outs]
    pretrain = pd.read_csv(first_run[1] / "train.csv").iloc[0]
    assert train[0].iloc[0]["critic/loss"] == pretrain["critic/loss"]
    # Two seeds, two independent runs, each a complete run folder of its own.
    assert curves[0]["return"].iloc[0] != curves[1]["return"].iloc[0]
    assert train[0].iloc[0]["critic/loss"] != train[1].iloc[0]["critic/loss"]
    for out, seed in zip(outs, (0, 1), strict=True):
        assert json.loads((out / "status.json").read_text())["status"] == "complete"
        config = json.loads((out / "config.json").read_text())
        assert config["config"]["seed"] == seed and config["config"]["encoder_path"]
        assert np.isfinite(pd.read_csv(out / "curve.csv")[columns].to_numpy()).all()


def test_only_td3_based_methods_batch_seeds(capsys):
    from helpers import run_cli

    code, _, err = run_cli(capsys, "train", "bc", "--scale", "smoke", "--seeds", "0-1")
    assert code == 2 and "bc cannot train several seeds in one process" in err
    assert "`lwail methods` marks them '--seeds'" in err
    code, out, _ = run_cli(capsys, "methods")
    marked = {line.split()[0] for line in out.splitlines() if "[--seeds: in one process]" in line}
    assert {"lwail", "lwail-noemb", "td3", "td3-sigmoid"} <= marked and "bc" not in marked
    code, _, err = run_cli(capsys, "train", "td3", "--seed", "3", "--seeds", "0-1")
    assert code == 2 and "not both" in err
