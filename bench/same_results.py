"""Did a change alter what a run computes? A smoke run from two commits, compared row by row.

A speed change (a fused op, a batched path) should leave the numbers alone. This trains the same
smoke run at `BASE` and at the working tree (or `--new` REV), each in a fresh process on one
thread with its own data folder, and compares every run file's numbers exactly (wall-clock
columns aside). With several `--seeds` the seeds train batched in one process, as
`lwail train --seeds` does. Exit status 0 when every file is identical, 1 when one differs.

Usage: python bench/same_results.py BASE [--new REV] [--method lwail] [--task hopper]
       [--seeds 0,1] [--out results/checks/same-results.txt]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd
from ab_commits import ROOT, checkout, commit_of  # bench/ is the script's folder

from lwail.io import write_text
from lwail.runs import git_commit

CHILD = """
import sys
from pathlib import Path
root = Path.cwd()
sys.path.insert(0, str(root))
import torch
torch.set_num_threads(1)
import lwail
assert Path(lwail.__file__).resolve().is_relative_to(root), lwail.__file__
from lwail.data.random import random_dataset
from lwail.methods import run_method, run_method_seeds
try:
    from lwail.experiments.registry import get_method
except ModuleNotFoundError:  # a commit from before the registry had its own module
    from lwail.methods import get_method
from lwail.paths import data_home
from lwail.tasks import get_task
out, seeds = Path({out!r}), {seeds!r}
with data_home(out / "home"):
    expert = random_dataset(get_task({task!r}), size=2000, seed=1)
    method = get_method({method!r})
    configs = [
        method.config("smoke", task={task!r}, seed=s, expert_dataset=expert, num_trajectories=None)
        for s in seeds
    ]
    folders = [out / f"seed{{s}}" for s in seeds]
    if len(seeds) == 1:
        run_method(method, configs[0], folders[0], progress=False)
    else:
        run_method_seeds(method, configs, folders, progress=False)
"""

RUN_FILES = ("curve.csv", "train.csv")
WALL_CLOCK = ("wall_time_s",)


def train(tree: Path, out: Path, args: argparse.Namespace, seeds: list[int]) -> None:
    """The smoke run(s) of `tree`'s code into `out`, in a fresh process."""
    code = CHILD.format(out=str(out), seeds=seeds, task=args.task, method=args.method)
    done = subprocess.run([sys.executable, "-c", code], cwd=tree, capture_output=True, text=True)
    if done.returncode:
        sys.exit(f"same_results: the run at {tree} failed:\n{done.stderr[-3000:]}")


def differences(base: Path, new: Path, seeds: list[int]) -> list[str]:
    """One line per run file: identical, or where it first differs."""
    lines = []
    for seed in seeds:
        for name in RUN_FILES:
            frames = [
                pd.read_csv(side / f"seed{seed}" / name).drop(
                    columns=list(WALL_CLOCK), errors="ignore"
                )
                for side in (base, new)
            ]
            try:
                pd.testing.assert_frame_equal(*frames, check_exact=True)
                lines.append(f"seed {seed} {name}: identical ({len(frames[0])} rows)")
            except AssertionError as error:
                first = " ".join(str(error).split())[:300]
                lines.append(f"seed {seed} {name}: DIFFERS: {first}")
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", help="the commit to compare against (any git revision)")
    parser.add_argument("--new", help="the other commit (default: this working tree)")
    parser.add_argument("--method", default="lwail")
    parser.add_argument("--task", default="hopper")
    parser.add_argument("--seeds", default="0", help="comma-separated; several train batched")
    parser.add_argument("--out", help="also write the report to this file")
    args = parser.parse_args()
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        sys.exit(
            f"same_results: --seeds takes comma-separated integers (e.g. 0,1), not {args.seeds!r}"
        )
    base_commit = commit_of(args.base)
    new_commit = commit_of(args.new) if args.new else None
    with tempfile.TemporaryDirectory() as tmp, checkout(base_commit) as base_tree:
        if new_commit:
            with checkout(new_commit) as new_tree:
                train(new_tree, Path(tmp) / "new", args, seeds)
        else:
            train(ROOT, Path(tmp) / "new", args, seeds)
        train(base_tree, Path(tmp) / "base", args, seeds)
        lines = differences(Path(tmp) / "base", Path(tmp) / "new", seeds)
    new_name = new_commit[:7] if new_commit else f"the working tree ({git_commit()})"
    header = (
        f"{args.method} on {args.task}, smoke scale, seeds {args.seeds}"
        f"{' batched' if len(seeds) > 1 else ''}: {new_name} against {base_commit[:7]}"
    )
    command = "python bench/same_results.py " + " ".join(sys.argv[1:])
    report = "\n".join([f"$ {command}", header, *lines]) + "\n"
    print(report, end="")
    if args.out:
        write_text(Path(args.out), report)
    return 0 if all("DIFFERS" not in line for line in lines) else 1


if __name__ == "__main__":
    sys.exit(main())
