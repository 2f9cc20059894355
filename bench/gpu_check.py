"""Before the GPU bench: do the compiled TD3 updates give the eager numbers on this device?

A GPU session gets one short try, and `tests/` run on CPU only, where torch.compile makes no
CUDA graphs. So `bench/gpu.sh` first runs this: TD3 at the paper's sizes on Hopper-shaped
random batches, updated `--updates` times compiled as a GPU run is ('reduce-overhead': CUDA
graphs) beside the same TD3 eager, for one seed and for 3 seeds stacked. Few updates: over
many, Adam amplifies the last bits in which two kernels' sums differ. It prints one line per
comparison and exits 1 if any differ beyond float tolerance, so that the bench can fall back to
the eager update and still measure the rest.

Usage: python bench/gpu_check.py [--device cuda] [--updates 20]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from kernels import random_batch, td3_agent  # noqa: E402  (bench/: the script's folder)

from lwail.fast.stacked import StackedTD3  # noqa: E402
from lwail.rl.td3 import Batch, CompileMode  # noqa: E402
from lwail.training.loop import Agents, SingleAgent  # noqa: E402


def learner(seeds: int, device: str, mode: CompileMode | None) -> Agents:
    """One TD3, or `seeds` stacked, behind the training loop's `Agents` interface."""
    members = [td3_agent(compile_mode=mode, seed=s, device=device) for s in range(seeds)]
    if seeds == 1:
        return SingleAgent(members[0])
    return StackedTD3(members, [a.generator for a in members])  # type: ignore[misc]


def differences(got: Agents, expected: Agents, seeds: int, device: str) -> list[str]:
    """Where the two learners' actions differ beyond float tolerance, seed by seed."""
    problems = []
    probe = random_batch(999, device).obs
    for k in range(seeds):
        try:
            torch.testing.assert_close(
                got.act(k, probe), expected.act(k, probe), rtol=1e-3, atol=1e-4
            )
        except AssertionError as error:
            problems.append(f"seed {k}: {str(error).splitlines()[0]}")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda", choices=["cpu", "cuda"])
    parser.add_argument("--updates", type=int, default=20)
    args = parser.parse_args()
    device = args.device
    mode: CompileMode = "reduce-overhead" if device == "cuda" else "default"
    failed = False
    for seeds in (1, 3):
        start = time.perf_counter()
        compiled, eager = learner(seeds, device, mode), learner(seeds, device, None)
        for step in range(args.updates):
            batch = Batch.stack([random_batch(100 * s + step, device) for s in range(seeds)])
            compiled.update(batch)
            eager.update(batch)
        problems = differences(compiled, eager, seeds, device)
        failed |= bool(problems)
        print(
            f"{seeds} seed(s), compile_mode={mode} vs eager, {args.updates} updates on {device}: "
            + ("; ".join(problems) if problems else "same actions")
            + f" ({time.perf_counter() - start:.0f} s)",
            flush=True,
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
