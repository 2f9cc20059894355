"""TD3 on the true reward and on its sigmoid (Table 10): the project's TD3, same loop as LWAIL."""

from __future__ import annotations

from lwail.config import OffPolicyConfig
from lwail.methods import Method
from lwail.rl.rewards import EnvReward, SigmoidEnvReward
from lwail.runs import Run
from lwail.training.loop import train_off_policy


def train_td3(config: OffPolicyConfig, run: Run, progress: bool = True) -> None:
    train_off_policy(config, EnvReward(), run, progress)


def train_td3_sigmoid(config: OffPolicyConfig, run: Run, progress: bool = True) -> None:
    train_off_policy(config, SigmoidEnvReward(), run, progress)


METHODS = (
    Method(
        "td3",
        OffPolicyConfig,
        train_td3,
        "TD3 on the true reward (Table 10)",
        reward=lambda config, run: EnvReward(),
        demonstrations=False,
    ),
    Method(
        "td3-sigmoid",
        OffPolicyConfig,
        train_td3_sigmoid,
        "TD3 on sigmoid(true reward) (Table 10)",
        reward=lambda config, run: SigmoidEnvReward(),
        demonstrations=False,
    ),
)
