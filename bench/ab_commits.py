"""Did a change make LWAIL's loop faster? The loop of `bench/throughput.py` from two commits,
measured in turn in fresh processes on the same threads, and the median of the rounds' ratios.

Rates on this machine drift by 10-35% within minutes, so two `make bench` runs an hour apart
cannot tell a 5% change from the weather; alternating the two versions round by round can. The
base commit is checked out into a temporary git worktree; the other side is this working tree
(or `--new` REV). Each side runs its own `bench/throughput.py` and its own `lwail`.

Usage: python bench/ab_commits.py BASE [--new REV] [--seeds 1] [--tiny] [--steps 2000]
       [--rounds 3] [--threads 1] [--out bench/results/ab.json]
`--tiny`: TD3 and the critic 16 units wide, as in host_ceiling (what the host's work per step
costs); the encoder stays the paper's, which every commit's bench can build.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from host_ceiling import TINY  # noqa: E402  (bench/ is the script's folder, first on sys.path)

from lwail.io import write_json, write_text  # noqa: E402

CHILD = """
import json, os, sys, tempfile
from pathlib import Path
root = Path.cwd()
sys.path[:0] = [str(root / "bench"), str(root)]
import torch
torch.set_num_threads({threads})
import lwail
assert Path(lwail.__file__).resolve().is_relative_to(root), lwail.__file__
from throughput import lwail_loop
from lwail.runs import git_commit
overrides = {overrides!r}
with tempfile.TemporaryDirectory() as tmp:
    os.environ["MINARI_DATASETS_PATH"] = str(Path(tmp) / "minari")
    os.environ["LWAIL_CACHE"] = str(Path(tmp) / "cache")
    result = lwail_loop({steps}, Path(tmp), seeds={seeds}, compile="on", overrides=overrides)
print("RESULT " + json.dumps({{**result, "commit": git_commit()}}))
"""


def commit_of(rev: str) -> str:
    """`rev`'s full commit hash; exits with one line if it names no commit."""
    done = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"],
        capture_output=True,
        text=True,
    )
    if done.returncode:
        sys.exit(f"ab_commits: {rev!r} is not a commit of {ROOT} (give a hash, branch or tag)")
    return done.stdout.strip()


@contextmanager
def checkout(rev: str) -> Iterator[Path]:
    """`rev` checked out (detached) into a temporary worktree, removed after."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        git = ["git", "-C", str(ROOT), "worktree"]
        subprocess.run([*git, "add", "--detach", "-q", str(tree), rev], check=True)
        try:
            yield tree
        finally:
            subprocess.run([*git, "remove", "--force", str(tree)], check=True)


def measure(tree: Path, args: argparse.Namespace) -> dict[str, Any]:
    """One loop of `tree`'s code in a fresh process."""
    overrides = TINY if args.tiny else {}
    code = CHILD.format(
        threads=args.threads, overrides=overrides, steps=args.steps, seeds=args.seeds
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, capture_output=True, text=True, env=os.environ
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode or not lines:
        sys.exit(f"the loop at {tree} failed:\n{done.stderr[-3000:]}")
    return json.loads(lines[-1].removeprefix("RESULT "))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", help="the commit to compare against (any git revision)")
    parser.add_argument("--new", help="the other commit (default: this working tree)")
    parser.add_argument("--seeds", type=int, default=1, help="seeds in one process")
    parser.add_argument("--tiny", action="store_true", help="16-unit networks")
    parser.add_argument("--steps", type=int, default=2000, help="measured env steps")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default=str(ROOT / "bench" / "results" / "ab.json"))
    args = parser.parse_args()
    base_commit = commit_of(args.base)
    new_commit = commit_of(args.new) if args.new else None
    rates: dict[str, list[dict[str, Any]]] = {"base": [], "new": []}
    with ExitStack() as stack:
        base = stack.enter_context(checkout(base_commit))
        new = stack.enter_context(checkout(new_commit)) if new_commit else ROOT
        trees = {"base": base, "new": new}
        for r in range(1, args.rounds + 1):
            for side, tree in trees.items():
                result = measure(tree, args)
                rates[side].append(result)
                rate = result["steps_per_s"]
                print(f"round {r}: {side} ({result['commit']}): {rate:.1f} env steps/s", flush=True)
    ratios = [
        n["steps_per_s"] / b["steps_per_s"]
        for b, n in zip(rates["base"], rates["new"], strict=True)
    ]
    what = f"{args.seeds} seed(s), {'16-unit' if args.tiny else 'paper'} networks"
    line = (
        f"{what}, {args.threads} thread(s): {rates['new'][0]['commit']} / "
        f"{rates['base'][0]['commit']}: {statistics.median(ratios):.3f}, median of "
        f"({', '.join(f'{x:.3f}' for x in ratios)})"
    )
    print(line)
    result = {
        "what": what,
        "threads": args.threads,
        "measured_steps": args.steps,
        "ratio_median": round(statistics.median(ratios), 3),
        "ratios": [round(x, 3) for x in ratios],
        "rounds": rates,
    }
    out = Path(args.out)
    write_json(out, result)
    write_text(out.with_suffix(".txt"), line + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
