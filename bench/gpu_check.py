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

from kernels import td3_agent  # noqa: E402  (bench/ is the script's folder, first on sys.path)

from lwail.stacked import StackedTD3  # noqa: E402
from lwail.td3 import TD3, Batch, CompileMode  # noqa: E402


def batch(seed: int, device: str, size: int = 256) -> Batch:
    g = torch.Generator(device=device).manual_seed(seed)
    rand = lambda *shape: torch.randn(shape, generator=g, device=device)  # noqa: E731
    return Batch(
        rand(size, 11), rand(size, 3).clamp(-1, 1), rand(size), rand(size, 11), torch.zeros(size)
    )


def learner(seeds: int, device: str, mode: CompileMode | None) -> TD3 | StackedTD3:
    members = [td3_agent(compile_mode=mode, seed=s, device=device) for s in range(seeds)]
    return members[0] if seeds == 1 else StackedTD3(members, [a.generator for a in members])


def update(learner: TD3 | StackedTD3, batches: list[Batch]) -> None:
    if isinstance(learner, StackedTD3):
        learner.update(batches)
    else:
        learner.update(batches[0])


def differences(got: TD3 | StackedTD3, expected: TD3 | StackedTD3, device: str) -> list[str]:
    """Where the two learners' actions differ beyond float tolerance, seed by seed."""
    problems = []
    probe = batch(999, device).obs
    seeds = len(got) if isinstance(got, StackedTD3) else 1
    for k in range(seeds):
        actions = [
            x.act(k, probe) if isinstance(x, StackedTD3) else x.act(probe) for x in (got, expected)
        ]
        try:
            torch.testing.assert_close(*actions, rtol=1e-3, atol=1e-4)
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
            batches = [batch(100 * s + step, device) for s in range(seeds)]
            update(compiled, batches)
            update(eager, batches)
        problems = differences(compiled, eager, device)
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
