"""What one step of LWAIL's loop costs the host when the arithmetic is nearly free.

The whole loop of `bench/throughput.py` (Hopper, the paper's schedule: warm-up phases, critic
updates every 4000 steps, pseudo-rewards), with TD3's, the critic's and the encoder's layers
shrunk to 16 units: what is left is the env, acting, storing, sampling, scoring, the ops'
launches and Python. On a GPU the update is one CUDA-graph replay and every other piece is a
handful of small kernels, each costing the host more than the same op on CPU, so the rates
measured here bound what the GPU path can reach with a host as fast as this one, whatever the
GPU: one run, and `--seeds` seeds in one process (whose envs step one after another). The
critic scores whole batches, as on a GPU (`lwail.rl.rewards.WassersteinReward`), not only the
pairs it has not scored, as on CPU.

Rounds alternate the two loops; the medians are reported.

Usage: python bench/host_ceiling.py [--threads 1] [--steps 4000] [--seeds 5] [--rounds 2]
       [--out bench/results]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from throughput import ROOT, lwail_loop  # bench/ is the script's folder, first on sys.path

from lwail.io import write_json, write_text
from lwail.runs import git_commit

TINY = {"td3.hidden": (16, 16), "critic.hidden": (16, 16)}
"""The shrunk networks (config fields); the batch (256) and the schedule are the paper's."""
TINY_PHI = (16, 16)
"""The shrunk encoder: the paper's phi is 256 wide, whose cached embeddings a whole batch's
scoring gathers, work a GPU does in microseconds and a CPU in a large part of a millisecond."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--steps", type=int, default=4000, help="measured env steps per seed")
    parser.add_argument("--seeds", type=int, default=5, help="seeds of the batched-seeds loop")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "bench" / "results"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rounds: list[dict[int, dict[str, Any]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("MINARI_DATASETS_PATH", str(Path(tmp) / "minari"))
        os.environ.setdefault("LWAIL_CACHE", str(Path(tmp) / "cache"))
        for r in range(1, args.rounds + 1):
            loops = {}
            for seeds in (1, args.seeds):
                loops[seeds] = lwail_loop(
                    args.steps,
                    Path(tmp),
                    seeds=seeds,
                    overrides=TINY,
                    score_whole_batch=True,
                    phi_hidden=TINY_PHI,
                )
                rate = loops[seeds]["steps_per_s"]
                print(f"round {r}: {seeds} seed(s): {rate:.1f} env steps/s summed", flush=True)
            rounds.append(loops)
    result: dict[str, Any] = {"threads": args.threads, "measured_steps_per_seed": args.steps}
    lines = []
    for seeds in (1, args.seeds):
        runs = sorted((r[seeds] for r in rounds), key=lambda x: x["steps_per_s"])
        median = runs[len(runs) // 2]
        rate = statistics.median(x["steps_per_s"] for x in runs)
        # the loop's section times are per iteration (one env step of every seed)
        per_iteration = median["ms_per_step"]
        result[f"seeds_{seeds}"] = {
            "steps_per_s_summed": round(rate, 1),
            "per_round": [round(x[seeds]["steps_per_s"], 1) for x in rounds],
            "ms_per_iteration": round(1e3 * seeds / rate, 3),
            "sections_ms_per_iteration": per_iteration,
        }
        lines.append(
            f"{seeds} seed(s), 16-unit networks and phi: {rate:.1f} env steps/s summed, "
            f"{1e3 * seeds / rate:.2f} ms per iteration: "
            + ", ".join(f"{k} {v:.2f}" for k, v in sorted(per_iteration.items()))
        )
    result.update(
        machine={"cpus": os.cpu_count(), "torch": torch.__version__},
        commit=git_commit(),
        date=time.strftime("%Y-%m-%d %H:%M:%S"),
    )
    print("\n".join(lines))
    out = Path(args.out)
    write_json(out / f"host-ceiling-{args.threads}thread.json", result)
    write_text(out / f"host-ceiling-{args.threads}thread.txt", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
