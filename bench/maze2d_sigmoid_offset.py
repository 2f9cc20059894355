"""Why TD3 on sigmoid(r) stays put on maze2d-medium-dense: the squashing, or the offset?

Usage: python bench/maze2d_sigmoid_offset.py [--steps N] [--out DIR]

sigmoid(r) = 0.5 + r/4 + O(r^3) near r = 0. From the fixed start the dense reward is about
0.001 a step, so TD3 on sigmoid(r) sees 0.5003 where TD3 on r sees 0.001: a 4x smaller spread
on top of a constant 0.5, which alone lifts every Q-value by 0.5 / (1 - gamma) = 50. This trains
TD3 on sigmoid(r) - 0.5 (the squashing kept, the offset removed) with Table 10's quick-scale
TD3 config, and sets its curve beside the committed td3 and td3-sigmoid runs. If it learns as
TD3 on r does, the offset is what holds the sigmoid run back.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from torch import Tensor

from lwail.config import OffPolicyConfig
from lwail.methods import Method, run_method
from lwail.report.frame import read_curve
from lwail.rl.rewards import EnvReward
from lwail.rl.td3 import Batch
from lwail.runs import Run
from lwail.training.loop import train_off_policy

TASK = "maze2d-medium-dense"
TABLE10 = Path(__file__).resolve().parent.parent / "results" / "quick" / "table10" / "quick"
COMMITTED = {"td3": "td3", "td3-sigmoid": "td3-sigmoid-reward"}


class CenteredSigmoidEnvReward(EnvReward):
    """sigmoid(true reward) - 0.5: Table 10's squashing without its constant offset."""

    def batch_rewards(self, batch: Batch) -> Tensor:
        return torch.sigmoid(batch.rewards) - 0.5


def train_td3_centered_sigmoid(config: OffPolicyConfig, run: Run, progress: bool = True) -> None:
    train_off_policy(config, CenteredSigmoidEnvReward(), run, progress)


def scores(run: Path) -> dict[int, float]:
    """Normalized score by evaluation step of a run folder."""
    curve = read_curve(run)
    return dict(zip(curve["step"].astype(int), curve["normalized_score"], strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--out", type=Path, default=Path("results/checks/maze2d-sigmoid-offset"))
    args = parser.parse_args()

    method = Method(
        "td3-centered-sigmoid",
        OffPolicyConfig,
        train_td3_centered_sigmoid,
        "TD3 on sigmoid(true reward) - 0.5 (diagnostic)",
    )
    # Table 10's quick-scale TD3 config (td3 and td3-sigmoid override no field), but the budget.
    config = method.config("quick", task=TASK, seed=0, total_steps=args.steps)
    run_method(method, config, args.out / TASK / "seed0")

    curves = {"sigmoid(r) - 0.5 (this run)": scores(args.out / TASK / "seed0")}
    for name, folder in COMMITTED.items():
        curves[f"{name} (committed)"] = scores(TABLE10 / folder / TASK / "seed0")
    steps = sorted(curves["sigmoid(r) - 0.5 (this run)"])
    print(f"{TASK}, seed 0, normalized score at each evaluation\n")
    print("| step | " + " | ".join(curves) + " |")
    print("| --- " * (len(curves) + 1) + "|")
    for step in steps:
        cells = [f"{c[step]:.1f}" if step in c else "" for c in curves.values()]
        print(f"| {step} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
