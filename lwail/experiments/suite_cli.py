"""`lwail suite ...`: list the paper's suites and run their grids (registered into the main CLI)."""

from __future__ import annotations

import argparse

from lwail.errors import UserError
from lwail.parsing import (
    non_negative_int,
    non_negative_number,
    path_name,
    positive_int,
    positive_number,
    seed_range,
)


def _names(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `suite` command group; each leaf sets `func(args) -> int`."""
    from lwail.catalog import SCALES, task_names
    from lwail.experiments.suites import suite_names

    suite = subparsers.add_parser("suite", help="the paper's tables and figures as grids of runs")
    commands = suite.add_subparsers(dest="suite_command", required=True, metavar="COMMAND")

    p = commands.add_parser("list", help="the suites, with their rows, tasks and trial counts")
    p.set_defaults(func=cmd_list)

    p = commands.add_parser("run", help="run a suite's grid (resumes: complete runs are kept)")
    p.add_argument(
        "name", help=f"a suite ({', '.join(suite_names())}) or the path of a suite .toml file"
    )
    p.add_argument("--scale", choices=SCALES, help="the budgets (default: the suite's, paper)")
    p.add_argument("--seeds", type=seed_range, help="e.g. 0-4, 0,2,5 or 3 (default: the suite's)")
    p.add_argument(
        "--methods", type=_names, help="only the rows of these methods (a,b; default: all)"
    )
    p.add_argument(
        "--tasks",
        type=_names,
        help=f"only these tasks (a,b; default: the suite's) of {', '.join(task_names())}",
    )
    p.add_argument(
        "--rows", type=_names, help="only these rows, by label or slug (a,b; default: all)"
    )
    p.add_argument("--out", type=path_name, help="storage root (default results/)")
    p.add_argument(
        "--executor",
        default="ray",
        choices=["ray", "serial"],
        help="ray: every run a Ray Tune trial (default); serial: one by one in this process",
    )
    p.add_argument(
        "--address",
        help="join a running Ray cluster (auto, or HOST:PORT; default: RAY_ADDRESS if set, "
        "else a local instance)",
    )
    p.add_argument(
        "--num-cpus",
        type=positive_int,
        help="CPUs of a local Ray instance (default: Ray's, the machine's)",
    )
    p.add_argument(
        "--cpus-per-trial",
        type=positive_number,
        default=1.0,
        help="CPUs a trial holds (default 1; its torch threads: the whole CPUs)",
    )
    p.add_argument(
        "--gpus-per-trial",
        type=non_negative_number,
        default=0.0,
        help="GPUs a trial holds, fractions share one (default 0; above 0 it trains on cuda)",
    )
    p.add_argument(
        "--max-failures",
        type=non_negative_int,
        default=2,
        help="retries of a trial that raises (default 2)",
    )
    p.add_argument("--max-concurrent", type=positive_int, help="trials at once (default: all fit)")
    p.add_argument("--no-reuse", action="store_true", help="never copy another suite's run")
    p.add_argument("--dry-run", action="store_true", help="list the trials and their state")
    p.set_defaults(func=cmd_run)


def cmd_list(args: argparse.Namespace) -> int:
    from lwail.experiments.suites import load_suite, suite_names

    print(f"{'suite':<10}{'rows':>6}{'paper':>7}{'tasks':>7}{'seeds':>7}{'trials':>8}  title")
    for name in suite_names():
        suite = load_suite(name)
        runnable = len(suite.runnable)
        trials = runnable * len(suite.tasks) * len(suite.seeds)
        title = suite.title if len(suite.title) <= 60 else suite.title[:57] + "..."
        print(
            f"{name:<10}{runnable:>6}{len(suite.rows) - runnable:>7}{len(suite.tasks):>7}"
            f"{len(suite.seeds):>7}{trials:>8}  {title}"
        )
    print("rows: runnable rows; paper: rows with the paper's numbers only; trials at the defaults")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from lwail.experiments.registry import all_methods
    from lwail.experiments.runner import Resources, run_trials
    from lwail.experiments.suites import DEFAULT_STORAGE, load_suite, plan, select_rows
    from lwail.io import check_writable_folder
    from lwail.runs import read_status

    suite = load_suite(args.name)
    storage = args.out or DEFAULT_STORAGE
    trials = plan(
        suite,
        scale=args.scale,
        seeds=args.seeds,
        methods=args.methods,
        tasks=args.tasks,
        rows=args.rows,
        storage=storage,
    )
    chosen = select_rows(suite, args.methods, args.rows)
    left_out = [r for r in suite.runnable if r not in chosen]
    if left_out:
        registry = all_methods()
        print(
            "not in this slice: "
            + ", ".join(
                r.label + ("" if r.method in registry else f" ({r.method}: not implemented yet)")
                for r in left_out
            )
        )
    resources = Resources(cpus=args.cpus_per_trial, gpus=args.gpus_per_trial)
    # what the run would refuse, a dry run refuses too
    check_writable_folder(storage, "storage (--out)")
    if args.executor == "serial" and args.address:
        raise UserError("--address joins a Ray cluster; it needs --executor ray")
    if args.executor == "serial" and resources.gpus > 0:
        import torch

        if not torch.cuda.is_available():
            raise UserError("--gpus-per-trial asks for CUDA, but torch sees no CUDA device here")
    if args.dry_run:
        for trial in trials:
            status = (read_status(trial.out) or {}).get("status", "not started")
            print(f"{trial.id:<60}{trial.method:<16}{status}")
        print(f"{len(trials)} trials; storage {storage}")
        return 0
    try:
        summary = run_trials(
            trials,
            storage=storage,
            executor=args.executor,
            resources=resources,
            max_failures=args.max_failures,
            max_concurrent=args.max_concurrent,
            address=args.address,
            num_cpus=args.num_cpus,
            reuse=not args.no_reuse,
        )
    except KeyboardInterrupt:
        print("interrupted: run the same command again to resume (complete runs are kept)")
        return 130
    counts = summary["counts"]
    return 0 if counts["failed"] == counts["unfinished"] == 0 else 1
