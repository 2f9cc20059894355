"""The library-backed baselines: smoke runs on real Hopper, GAIL's learning signal, the ICVF
discriminator's frozen encoder, imitation's tuned values and the method registry."""

from __future__ import annotations

import copy
import json

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch
from imitation.algorithms.adversarial.gail import GAIL
from imitation.data import rollout

from baselines.common import TrainLog, make_venv
from baselines.imitation_methods import (
    EmbeddedPairRewardNet,
    evaluation_batches,
    expert_trajectories,
    gail_net,
    library_logger,
    make_trainer,
    resolve,
    tuned_hyperparameters,
)
from baselines.lwail_ppo import PseudoRewardVecEnv
from lwail.buffer import ReplayBuffer
from lwail.config import CriticConfig
from lwail.critic import pseudo_reward
from lwail.encoders import Identity
from lwail.errors import UserError
from lwail.icvf import Phi
from lwail.methods import all_methods, get_method, run_method
from lwail.rewards import WassersteinReward
from lwail.runs import Run
from lwail.tasks import get_task

CURVE_COLUMNS = {
    "step",
    "return",
    "return_std",
    "normalized_score",
    "normalized_score_std",
    "episode_length",
    "true_reward_per_step",
}
METHODS = ["bc", "gail", "airl", "gail-icvf", "lwail-ppo"]


@pytest.mark.parametrize("name", METHODS)
def test_smoke_run_writes_a_complete_curve(tmp_path, hopper_expert, name):
    method = get_method(name)
    out = run_method(method, method.config("smoke", task="hopper"), tmp_path / name, progress=False)
    curve = pd.read_csv(out / "curve.csv")
    assert set(curve.columns) >= CURVE_COLUMNS
    saved = json.loads((out / "config.json").read_text())["config"]
    if name == "bc":  # steps are gradient batches (test_bc_budget_is_imitations_epochs)
        last = int(curve["step"].iloc[-1])
        assert curve["step"].tolist() == [0, *evaluation_batches(last, 3)]
    else:
        last = 1500
        assert curve["step"].tolist() == [0, 500, 1000, 1500]
    assert np.isfinite(curve[sorted(CURVE_COLUMNS)].to_numpy()).all()
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "complete" and status["steps"] == last
    assert saved["scale"] == "smoke"
    train = pd.read_csv(out / "train.csv")
    assert train["step"].between(1, last).all()
    if name == "lwail-ppo":
        assert curve["pseudo_reward"].between(0, 1).all()
        assert train["critic/updates"].max() == 3  # pretraining at 500, updates at 1000, 1500
        assert saved["ppo"]["learning_rate"] == 3e-4  # SB3's default, nothing left to resolve
    elif name == "bc":
        assert "bc/loss" in train.columns
    else:
        assert "disc/disc_loss" in train.columns and "gen/train/value_loss" in train.columns
        # what smoke scale does not set comes from imitation's tuned hopper file
        assert saved["hyperparameters_from"].endswith(
            f"{name.split('-')[0]}_seals_hopper_best_hp_eval.json"
        )
        assert saved["ppo"]["gamma"] == 0.995 and saved["ppo"]["n_envs"] == 2


def test_bc_budget_is_imitations_epochs(tmp_path, hopper_expert):
    method = get_method("bc")
    out = run_method(method, method.config("smoke"), tmp_path / "bc", progress=False)
    saved = json.loads((out / "config.json").read_text())["config"]
    # hopper's tuned file: 20 epochs; smoke scale changes only the batch size
    assert saved["n_epochs"] == 20 and saved["n_batches"] is None and saved["batch_size"] == 16
    pairs = sum(len(t.acts) for t in expert_trajectories(method.config(), get_task("hopper")))
    # imitation's data loader drops each epoch's last partial batch
    status = json.loads((out / "status.json").read_text())
    assert status["steps"] == pd.read_csv(out / "curve.csv")["step"].max() == 20 * (pairs // 16)


def test_bc_budget_set_in_batches_replaces_imitations(tmp_path, hopper_expert):
    method = get_method("bc")
    out = run_method(method, method.config("smoke", n_batches=7), tmp_path / "bc", progress=False)
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["n_epochs"] is None and saved["n_batches"] == 7
    assert pd.read_csv(out / "curve.csv")["step"].tolist() == [0, 3, 5, 7]
    both = method.config("smoke", n_batches=7, n_epochs=2)
    with pytest.raises(UserError, match="set one, not both"):
        run_method(method, both, tmp_path / "both", progress=False)
    assert not (tmp_path / "both").exists()


def test_bc_evaluations_spread_over_the_budget():
    assert evaluation_batches(300, 20) == list(range(15, 301, 15))
    assert evaluation_batches(10, 3) == [4, 7, 10]
    assert evaluation_batches(2, 5) == [1, 2]  # fewer batches than evaluations: every batch


@pytest.mark.parametrize("name", ["gail", "lwail-ppo"])
def test_same_seed_gives_the_same_curve(tmp_path, hopper_expert, name):
    method = get_method(name)
    curves = [
        pd.read_csv(
            run_method(method, method.config("smoke"), tmp_path / str(i), progress=False)
            / "curve.csv"
        ).drop(columns="wall_time_s")
        for i in range(2)
    ]
    pd.testing.assert_frame_equal(*curves)


def test_pseudo_reward_wrapper_scores_pairs_and_keeps_the_true_reward():
    task = get_task("hopper")
    expert = np.random.default_rng(0).normal(0, 1, (50, 11)).astype(np.float32)
    reward = WassersteinReward(
        encoder=Identity(11),
        config=CriticConfig(update_every=40, pretrain_steps=2, update_steps=2),
        expert_obs=expert,
        expert_next_obs=expert,
        learning_starts=40,
        device="cpu",
        generator=torch.Generator().manual_seed(0),
    )
    buffer = ReplayBuffer(11, 3, 40, "cpu")
    updates: list[int] = []
    venv = PseudoRewardVecEnv(
        make_venv(task, 2, seed=0), reward, buffer, lambda step, _: updates.append(step), "cpu"
    )
    obs = venv.reset()
    rng = np.random.default_rng(0)
    episodes_ended = 0
    for _ in range(100):  # 200 transitions: Hopper falls within them under random actions
        venv.step_async(rng.uniform(-1, 1, (2, 3)).astype(np.float32))
        critic = copy.deepcopy(reward.critic)  # the critic before this step's update, if any
        next_obs, rewards, dones, infos = venv.step_wait()
        true_next = np.array(
            [
                info["terminal_observation"] if done else o
                for o, done, info in zip(next_obs, dones, infos, strict=True)
            ]
        )
        with torch.no_grad():
            pair = (torch.as_tensor(x, dtype=torch.float32) for x in (obs, true_next))
            expected = pseudo_reward(critic, *pair)
        np.testing.assert_allclose(rewards, expected.numpy(), rtol=1e-5, atol=1e-6)
        assert all("true_reward" in info for info in infos)
        episodes_ended += int(dones.sum())
        recent_obs, recent_next = buffer.recent(2)
        np.testing.assert_allclose(recent_next.numpy(), true_next, rtol=1e-6)
        np.testing.assert_allclose(recent_obs.numpy(), obs, rtol=1e-6)
        obs = next_obs
    assert updates == [40, 80, 120, 160, 200] and buffer.added == 200 and episodes_ended > 0


def test_unknown_method_lists_the_valid_ones():
    with pytest.raises(UserError, match="unknown method 'nope'; valid: ") as error:
        get_method("nope")
    for name in [*METHODS, "lwail", "td3"]:
        assert name in all_methods() and name in str(error.value)


def test_tuned_values_fill_only_unset_fields():
    config = get_method("gail").config("paper", task="walker2d", demo_batch_size=7)
    values, source = tuned_hyperparameters("gail", get_task("walker2d"))
    resolved = resolve(config, values)
    assert source.endswith("gail_seals_walker_best_hp_eval.json")
    assert resolved.demo_batch_size == 7  # set by the user: kept
    assert resolved.ppo.rollout_steps == 16384 and resolved.ppo.clip_range == 0.4
    assert resolved.ppo.activation == "relu" and resolved.ppo.normalize_obs
    bc_values, _ = tuned_hyperparameters("bc", get_task("halfcheetah-mismatch"))
    assert bc_values["batch_size"] == 64 and bc_values["net_arch"] == (32, 32)
    assert bc_values["n_epochs"] == 20 and "n_batches" not in bc_values
    bc_maze, _ = tuned_hyperparameters("bc", get_task("maze2d-umaze"))
    assert bc_maze["n_batches"] == 50_000 and "n_epochs" not in bc_maze  # train_imitation.py
    _, maze = tuned_hyperparameters("gail", get_task("maze2d-umaze"))
    assert "script defaults" in maze


def random_transitions(n: int, seed: int) -> dict[str, np.ndarray]:
    """`n` (s, a, s', done) of uniform random actions on Hopper."""
    env = gym.make("Hopper-v5")
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows: dict[str, list] = {"obs": [], "acts": [], "next_obs": [], "dones": []}
    while len(rows["obs"]) < n:
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        next_obs, _, terminated, truncated, _ = env.step(action)
        for key, value in zip(rows, (obs, action, next_obs, terminated), strict=True):
            rows[key].append(value)
        obs = env.reset()[0] if terminated or truncated else next_obs
    return {key: np.array(value) for key, value in rows.items()}


def small_gail(tmp_path, hopper_expert, reward_net=None):
    """imitation's GAIL as `gail` builds it, at smoke scale, with Hopper's tuned values."""
    method = get_method("gail")
    task = get_task("hopper")
    config = method.config("smoke", task="hopper", demo_batch_size=16)
    config = resolve(config, tuned_hyperparameters("gail", task)[0])
    env = task.make_env()
    if reward_net is None:
        reward_net = gail_net(config, task, env.observation_space, env.action_space)
    run = Run(tmp_path / "run", "gail", {})
    logger = library_logger(str(tmp_path), TrainLog(run, lambda: 0, "test"))
    trajectories = expert_trajectories(config, task)
    expert_rng = torch.Generator().manual_seed(0)
    return make_trainer(
        config, task, GAIL, reward_net, trajectories, logger, str(tmp_path), expert_rng
    )


def test_gail_discriminator_loss_falls_on_fixed_data(tmp_path, hopper_expert):
    torch.manual_seed(0)
    trainer = small_gail(tmp_path, hopper_expert)
    config = get_method("gail").config()
    expert = rollout.flatten_trajectories(expert_trajectories(config, get_task("hopper")))
    expert_samples = {
        "obs": expert.obs[:16],
        "acts": expert.acts[:16],
        "next_obs": expert.next_obs[:16],
        "dones": expert.dones[:16],
    }
    gen_samples = random_transitions(16, seed=1)
    losses = [
        trainer.train_disc(expert_samples=expert_samples, gen_samples=gen_samples)["disc_loss"]
        for _ in range(300)
    ]
    assert losses[-1] < 0.25 * losses[0], (losses[0], losses[-1])


def test_icvf_discriminator_uses_a_frozen_encoder(tmp_path, hopper_expert):
    torch.manual_seed(0)
    env = gym.make("Hopper-v5")
    phi = Phi(11, (16, 16))
    net = EmbeddedPairRewardNet(env.observation_space, env.action_space, encoder=phi)
    batch = random_transitions(32, seed=2)
    obs, next_obs = (torch.as_tensor(batch[k], dtype=torch.float32) for k in ("obs", "next_obs"))
    acts, dones = torch.as_tensor(batch["acts"]), torch.as_tensor(batch["dones"])
    net.eval()  # keep the RunningNorm statistics fixed while comparing outputs
    before = net(obs, acts, next_obs, dones)
    assert before.shape == (32,)
    with torch.no_grad():
        phi.net[0].weight.mul_(2.0)
    assert not torch.allclose(net(obs, acts, next_obs, dones), before)

    trainer = small_gail(tmp_path, hopper_expert, reward_net=net)
    phi_weights = [p.detach().clone() for p in phi.parameters()]
    mlp_weights = [p.detach().clone() for p in net.mlp.parameters()]
    expert = {k: v[:16] for k, v in batch.items()}
    gen = random_transitions(16, seed=3)
    for _ in range(5):
        trainer.train_disc(expert_samples=expert, gen_samples=gen)
    assert all(torch.equal(a, b) for a, b in zip(phi_weights, phi.parameters(), strict=True))
    assert any(
        not torch.equal(a, b) for a, b in zip(mlp_weights, net.mlp.parameters(), strict=True)
    )
