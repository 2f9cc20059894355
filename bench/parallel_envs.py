"""Would the batched seeds' envs step faster in parallel? K Hopper envs, one after another,
beside gymnasium's AsyncVectorEnv (a process per env, shared memory, same-step autoreset, as the
loop would need) and beside a thread pool, on the same random actions.

The loop (`lwail.training.loop.collect`) steps the K seeds' envs one after another: 0.64 of the 3.36
ms per iteration of 5 seeds in `bench/host_ceiling.py`. Parallel stepping pays only where a
Hopper step (about 0.1 ms) outweighs handing it to a worker and back, which depends on the
machine's cores; this measures it. Rounds alternate the three; the medians are reported.

Usage: python bench/parallel_envs.py [--seeds 5] [--steps 3000] [--rounds 3] [--out bench/results]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lwail.io import write_json, write_text  # noqa: E402
from lwail.runs import git_commit  # noqa: E402
from lwail.tasks import get_task  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=3000, help="steps of every env per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "bench" / "results"))
    args = parser.parse_args()
    task, k = get_task("hopper"), args.seeds
    actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, k, task.act_dim))
    actions = actions.astype(np.float32)
    envs = [task.make_env() for _ in range(k)]
    for seed, env in enumerate(envs):
        env.reset(seed=seed)

    def step_one(i: int, action: np.ndarray) -> None:
        _, _, terminated, truncated, _ = envs[i].step(action)
        if terminated or truncated:
            envs[i].reset()

    def one_after_another() -> None:
        for row in actions:
            for i in range(k):
                step_one(i, row[i])

    processes = AsyncVectorEnv([task.make_env] * k, autoreset_mode=AutoresetMode.SAME_STEP)
    processes.reset(seed=list(range(k)))

    def in_processes() -> None:
        for row in actions:
            processes.step(row)

    pool = ThreadPoolExecutor(min(k, os.cpu_count() or 1))

    def in_threads() -> None:
        for row in actions:
            list(pool.map(step_one, range(k), row))

    sides: dict[str, Callable[[], None]] = {
        "one after another": one_after_another,
        "processes (AsyncVectorEnv)": in_processes,
        "threads": in_threads,
    }
    times: dict[str, list[float]] = {name: [] for name in sides}
    try:
        for _ in range(args.rounds):
            for name, side in sides.items():
                start = time.perf_counter()
                side()
                times[name].append((time.perf_counter() - start) / args.steps * 1e3)
    finally:
        processes.close()
        pool.shutdown()
    base = times["one after another"]
    lines = [f"{k} Hopper envs, one step of each, {os.cpu_count()} CPUs:"]
    result: dict[str, object] = {"seeds": k, "cpus": os.cpu_count(), "steps": args.steps}
    for name, per_round in times.items():
        ratios = [b / t for b, t in zip(base, per_round, strict=True)]
        ms, speedup = statistics.median(per_round), statistics.median(ratios)
        result[name] = {"ms": round(ms, 3), "speedup": round(speedup, 2), "per_round": per_round}
        lines.append(f"  {name}: {ms:.3f} ms, {speedup:.2f}x one after another")
    result.update(commit=git_commit(), date=time.strftime("%Y-%m-%d %H:%M:%S"))
    print("\n".join(lines))
    out = Path(args.out)
    name = f"parallel-envs-{os.cpu_count()}cpu"
    write_json(out / f"{name}.json", result)
    write_text(out / f"{name}.txt", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
