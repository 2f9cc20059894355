"""ICVF training speed: the stacked ensemble (`lwail.fast.stacked_icvf`, what `lwail icvf train`
runs) against the reference (`lwail.rl.icvf.ICVF`, the implementation it replaced), in one
process on one torch thread, on the same batches, in alternating rounds so that a busy machine
slows both alike. Also what bounds a step: its float32 matmul arithmetic, against this core's
matmul rate.

    python bench/icvf.py [--rounds 5] [--steps 40] [--out bench/results/icvf.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from lwail.fast.stacked_icvf import StackedICVF
from lwail.io import write_json
from lwail.rl.icvf import ICVF, GoalSampler, ICVFConfig
from lwail.runs import cpu_model, cpu_simd


def matmul_flops_per_step(obs_dim: int, config: ICVFConfig) -> dict[str, float]:
    """Multiply-adds x 2 of one update, batch B, width d (hidden (d, d)), ensemble E: the
    targets' forward (phi on 2B states, psi on 2B goals, T on B, A and B on 2B rows each: the
    stacked path shares them), the members' forward (psi 2B, phi B, T B, A B, B B) and their
    backward (twice the forward, less the first layers' input gradients)."""
    b, d, e = config.batch_size, config.hidden[-1], config.ensemble
    first, square = obs_dim * d, d * d
    targets = 2 * b * (first + square) * 2 + b * 2 * square + 2 * b * square * 2
    members_forward = (
        2 * b * (first + square) + b * (first + square) + 2 * b * square + 2 * b * square
    )
    members_backward = 2 * members_forward - (2 * b * first + b * first)
    total = 2 * e * (targets + members_forward + members_backward)
    return {"gflop_per_step": total / 1e9}


def matmul_rate() -> float:
    """GFLOP/s of a (512, 256) x (256, 256) float32 matmul, a typical layer of the step."""
    x, w = torch.randn(512, 256), torch.randn(256, 256)
    for _ in range(20):
        x @ w
    start, n = time.perf_counter(), 300
    for _ in range(n):
        x @ w
    return 512 * 256 * 256 * 2 * n / (time.perf_counter() - start) / 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=40, help="updates per round and method")
    parser.add_argument("--obs-dim", type=int, default=17, help="HalfCheetah's and Walker2d's")
    parser.add_argument("--out", type=Path, default=Path("bench/results/icvf.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = ICVFConfig()
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((100_000, args.obs_dim)).astype(np.float32)
    ends = np.zeros(len(obs), bool)
    ends[999::1000] = True  # 1000-step trajectories, as MuJoCo's random data mostly have
    sampler = GoalSampler(obs, obs, ends, config, np.random.default_rng(0))
    batches = [sampler.sample(config.batch_size) for _ in range(args.steps)]
    torch.manual_seed(0)
    reference = ICVF(args.obs_dim, config)
    stacked = StackedICVF(reference)
    rates: dict[str, list[float]] = {"reference": [], "stacked": []}
    for model in (reference, stacked):  # warm-up: allocator, MKL's first calls
        for batch in batches[:5]:
            model.update(batch)
    for _ in range(args.rounds):
        for name, model in (("reference", reference), ("stacked", stacked)):
            start = time.perf_counter()
            for batch in batches:
                model.update(batch)
            rates[name].append(len(batches) / (time.perf_counter() - start))
    ratios = [s / r for s, r in zip(rates["stacked"], rates["reference"], strict=True)]
    flops = matmul_flops_per_step(args.obs_dim, config)["gflop_per_step"]
    rate = matmul_rate()
    result = {
        "cpu": cpu_model(),
        "simd": cpu_simd(),
        "torch": torch.__version__,
        "threads": 1,
        "obs_dim": args.obs_dim,
        "reference_steps_per_s": round(statistics.median(rates["reference"]), 2),
        "stacked_steps_per_s": round(statistics.median(rates["stacked"]), 2),
        "speedup_median": round(statistics.median(ratios), 3),
        "speedup_per_round": [round(r, 3) for r in ratios],
        "matmul_gflop_per_step": round(flops, 3),
        "matmul_gflop_per_s": round(rate, 1),
        "matmul_bound_steps_per_s": round(rate / flops, 2),
    }
    write_json(args.out, result)
    print(json.dumps(result, indent=2))
    print(
        f"stacked ICVF: {result['stacked_steps_per_s']} steps/s, {result['speedup_median']}x the "
        f"reference's {result['reference_steps_per_s']}; its matmuls alone, "
        f"{flops:.2f} GFLOP a step at {rate:.0f} GFLOP/s, allow at most "
        f"{result['matmul_bound_steps_per_s']} steps/s"
    )


if __name__ == "__main__":
    main()
