"""Which loop a plain LWAIL run should use: the reference loop (`lwail.algorithm.
train_reference`, which re-encodes every replay batch) or the fast one (`lwail.training.loop`, with
cached embeddings), on Hopper with the paper's hyperparameters, measured in one process.

Each loop trains from step 0 to WARMUP + `--steps`; its rate is env steps per second between
its evaluations at WARMUP and at the end (one TD3 update per step, the critic on its schedule),
read from curve.csv's wall clock. The loops alternate `--rounds` times; the ratio printed is
the median of the rounds' fast / reference ratios. Only the ratio means anything: absolute
rates move with the machine's load.

Usage: python bench/reference_loop.py [--steps 2000] [--rounds 2] [--threads 1]
       [--out bench/results/reference-loop.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
from pathlib import Path

import pandas as pd
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lwail.algorithm import train_reference  # noqa: E402
from lwail.data.random import random_dataset  # noqa: E402
from lwail.experiments.registry import get_method  # noqa: E402
from lwail.io import write_json  # noqa: E402
from lwail.methods import Method, run_method  # noqa: E402
from lwail.rl.icvf import Phi, save_encoder  # noqa: E402
from lwail.runs import git_commit  # noqa: E402
from lwail.tasks import get_task  # noqa: E402

WARMUP = 10_000
"""The paper's uniform-random phase; the timed window starts after it."""


def rate(method: Method, steps: int, workdir: Path, name: str) -> float:
    """Env steps per second of `method`'s loop over the `steps` steps after the warm-up."""
    task = get_task("hopper")
    # Speed depends on the encoder's shape, not its training: a fresh phi of the paper's shape,
    # and random pairs standing in as the expert's.
    encoder = workdir / "phi.pt"
    if not encoder.exists():
        save_encoder(Phi(task.obs_dim), encoder, {"purpose": "benchmark"})
    config = method.config(
        "paper",
        task="hopper",
        total_steps=WARMUP + steps,
        eval_every=WARMUP,
        eval_episodes=1,
        encoder=str(encoder),
        expert_dataset=random_dataset(task, size=2000, seed=1),
        num_trajectories=None,
        compile="off",
        # pretraining ends before the timed window; shortened, the bench ends sooner
        **{"critic.pretrain_steps": 100},
    )
    out = run_method(method, config, workdir / name, force=True, progress=False)
    wall = pd.read_csv(out / "curve.csv").set_index("step")["wall_time_s"]
    return steps / (wall[WARMUP + steps] - wall[WARMUP])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "bench/results/reference-loop.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    fast = get_method("lwail")
    reference = dataclasses.replace(fast, train=train_reference)
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.rounds):
            ref_rate = rate(reference, args.steps, Path(tmp), f"reference{i}")
            fast_rate = rate(fast, args.steps, Path(tmp), f"fast{i}")
            rounds.append({"reference_steps_per_s": ref_rate, "fast_steps_per_s": fast_rate})
            print(f"round {i}: reference {ref_rate:.0f} steps/s, fast {fast_rate:.0f} steps/s")
    ratio = statistics.median(r["fast_steps_per_s"] / r["reference_steps_per_s"] for r in rounds)
    print(f"fast / reference: {ratio:.2f}x ({args.threads} thread(s), median of {args.rounds})")
    write_json(
        args.out,
        {"commit": git_commit(), "threads": args.threads, "rounds": rounds, "ratio": ratio},
    )


if __name__ == "__main__":
    main()
