"""imitation 1.0.1 is installed without its stale pins (gymnasium~=0.29, SB3~=2.2.1): prove its
BC, GAIL and AIRL still train on the gymnasium, SB3 and torch installed here."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from imitation.algorithms import bc
from imitation.algorithms.adversarial.airl import AIRL
from imitation.algorithms.adversarial.gail import GAIL
from imitation.data import rollout
from imitation.data.types import Trajectory
from imitation.data.wrappers import RolloutInfoWrapper
from imitation.rewards.reward_nets import BasicRewardNet, BasicShapedRewardNet
from imitation.util.networks import RunningNorm
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv


@pytest.fixture(scope="module")
def hopper_trajectories() -> list[Trajectory]:
    env = gym.make("Hopper-v5")
    rng = np.random.default_rng(0)
    trajectories = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        observations, actions = [obs], []
        done = False
        while not done and len(actions) < 100:
            action = rng.uniform(-1, 1, 3).astype(np.float32)
            obs, _, terminated, truncated, _ = env.step(action)
            observations.append(obs)
            actions.append(action)
            done = terminated or truncated
        trajectories.append(
            Trajectory(
                obs=np.array(observations), acts=np.array(actions), infos=None, terminal=done
            )
        )
    return trajectories


def venv() -> DummyVecEnv:
    return DummyVecEnv([lambda: RolloutInfoWrapper(gym.make("Hopper-v5"))])


def test_bc_trains(hopper_trajectories):
    env = gym.make("Hopper-v5")
    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        demonstrations=rollout.flatten_trajectories(hopper_trajectories),
        rng=np.random.default_rng(0),
        device="cpu",
    )
    before = [p.detach().clone() for p in trainer.policy.parameters()]
    trainer.train(n_batches=5)
    assert any(
        not torch.equal(a, b) for a, b in zip(before, trainer.policy.parameters(), strict=True)
    )


@pytest.mark.parametrize("algorithm", [GAIL, AIRL])
def test_adversarial_trains(hopper_trajectories, algorithm):
    env = venv()
    learner = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    net_class = BasicRewardNet if algorithm is GAIL else BasicShapedRewardNet
    reward_net = net_class(
        env.observation_space, env.action_space, normalize_input_layer=RunningNorm
    )
    trainer = algorithm(
        demonstrations=hopper_trajectories,
        demo_batch_size=32,
        gen_replay_buffer_capacity=128,
        n_disc_updates_per_round=2,
        venv=env,
        gen_algo=learner,
        reward_net=reward_net,
        allow_variable_horizon=True,  # Hopper terminates early
    )
    before = [p.detach().clone() for p in reward_net.parameters()]
    trainer.train(total_timesteps=128)
    assert any(not torch.equal(a, b) for a, b in zip(before, reward_net.parameters(), strict=True))
