"""`lwail data ...`: make, import, list and verify datasets (registered into the main CLI).

The commands import what they use (Minari, MuJoCo, torch) when they run, not when the parser is
built: `lwail --help` answers at once.
"""

from __future__ import annotations

import argparse

from lwail.catalog import task_names
from lwail.errors import UserError
from lwail.parsing import budget, non_negative_number, path_name, path_text, positive_int, seed

D4RL_SIZE = 1_000_000
"""`lwail.data.random.D4RL_SIZE`, here so that building the parser imports no Minari
(tests/test_cli.py checks they agree)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `data` command group; each leaf sets `func(args) -> int`."""
    data = subparsers.add_parser("data", help="make, import, list and verify datasets")
    commands = data.add_subparsers(dest="data_command", required=True, metavar="COMMAND")
    names = task_names()
    tasks = ", ".join(names)

    p = commands.add_parser("random", help="uniform-random-action data (D4RL random-v2 recipe)")
    p.add_argument("task", metavar="TASK", choices=names, help=tasks)
    p.add_argument(
        "--size",
        type=budget,
        default=D4RL_SIZE,
        help="transitions (default: %(default)s, D4RL's)",
    )
    p.add_argument("--seed", type=seed, default=0, help="default: %(default)s")
    p.set_defaults(func=_random)

    p = commands.add_parser("expert", help="record expert episodes from a policy")
    p.add_argument("task", metavar="TASK", choices=names, help=tasks)
    p.add_argument(
        "--policy", type=path_text, required=True, help="SB3 .zip file, or 'waypoint' for maze2d"
    )
    p.add_argument(
        "--vecnormalize",
        type=path_text,
        help="VecNormalize .pkl, a pickle: loaded only when named here (a zip with "
        "<zip stem>-vecnormalize.pkl beside it is refused without it; default: none)",
    )
    p.add_argument("--episodes", type=positive_int, default=10, help="default: %(default)s")
    sampling = p.add_mutually_exclusive_group()
    sampling.add_argument(
        "--deterministic",
        dest="deterministic",
        action="store_true",
        default=True,
        help="the policy's mean action (default)",
    )
    sampling.add_argument(
        "--stochastic",
        dest="deterministic",
        action="store_false",
        help="sample the policy's actions",
    )
    p.add_argument("--seed", type=seed, default=0, help="default: %(default)s")
    p.add_argument(
        "--noise",
        type=non_negative_number,
        default=0.0,
        help="Gaussian action noise std, in action bounds (default: %(default)s)",
    )
    p.add_argument("--id", dest="dataset_id", help="dataset id (default: lwail/TASK/expert-v0)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.set_defaults(func=_expert)

    p = commands.add_parser("import", help="import a D4RL-style .hdf5 or .npz transition file")
    p.add_argument("task", metavar="TASK", choices=names, help=tasks)
    p.add_argument(
        "file", type=path_name, metavar="FILE", help="D4RL-style .hdf5, or .npz with the same keys"
    )
    p.add_argument("--id", dest="dataset_id", help="dataset id (default: lwail/TASK/<stem>-v0)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.set_defaults(func=_import)

    p = commands.add_parser("download", help="fetch a Minari remote dataset (needs the network)")
    p.add_argument("dataset_id", metavar="ID", help="e.g. mujoco/hopper/expert-v0")
    p.set_defaults(func=_download)

    p = commands.add_parser("list", help="local datasets with their sizes and how they were made")
    p.set_defaults(func=_list)

    p = commands.add_parser(
        "verify", help="check datasets against the checksums written when they were made"
    )
    p.add_argument("dataset_id", nargs="?", metavar="ID", help="one dataset (default: all local)")
    p.set_defaults(func=_verify)


def _download(args: argparse.Namespace) -> int:
    from lwail.data.store import download

    download(args.dataset_id)
    print(f"downloaded {args.dataset_id}")
    return 0


def _random(args: argparse.Namespace) -> int:
    from lwail.data.random import random_dataset
    from lwail.tasks import get_task

    task = get_task(args.task)
    dataset_id = random_dataset(task, args.size, args.seed, progress=True)
    print(f"{dataset_id}: {_summary(dataset_id)}")
    return 0


def _expert(args: argparse.Namespace) -> int:
    import numpy as np

    from lwail.data.experts import record_expert
    from lwail.tasks import get_task

    task = get_task(args.task)
    dataset_id, returns = record_expert(
        task,
        args.policy,
        args.episodes,
        args.deterministic,
        args.seed,
        args.dataset_id,
        args.noise,
        vecnormalize=args.vecnormalize,
        overwrite=args.overwrite,
        progress=True,
    )
    for i, ret in enumerate(returns):
        print(f"episode {i}: return {ret:.1f} (normalized {task.normalized_score(ret):.1f})")
    mean = float(np.mean(returns))
    print(
        f"mean return {mean:.1f} ± {np.std(returns):.1f} "
        f"(normalized {task.normalized_score(mean):.1f}) -> {dataset_id}"
    )
    return 0


def _import(args: argparse.Namespace) -> int:
    from lwail.data.importers import import_file
    from lwail.tasks import get_task

    task = get_task(args.task)
    dataset_id, _ = import_file(task, args.file, args.dataset_id, overwrite=args.overwrite)
    print(f"{dataset_id}: {_summary(dataset_id)}")
    return 0


def _summary(dataset_id: str) -> str:
    from lwail.data.store import dataset_metadata

    meta = dataset_metadata(dataset_id)
    made = meta.get("lwail", {})
    parts = [f"{meta['total_episodes']} episodes", f"{meta['total_steps']} steps"]
    if "mean_return" in made:
        parts.append(f"mean return {made['mean_return']:.1f}")
        parts.append(f"normalized {made['normalized_score']:.1f}")
    for key in ("kind", "policy", "seed", "deterministic"):
        if key in made:
            parts.append(f"{key} {made[key]}")
    return ", ".join(parts)


def _list(args: argparse.Namespace) -> int:
    from lwail.data.store import datasets_root, local_dataset_ids

    ids = local_dataset_ids()
    if not ids:
        print(f"no datasets under {datasets_root()}")
    for dataset_id in ids:
        print(f"{dataset_id}: {_summary(dataset_id)}")
    return 0


def _verify(args: argparse.Namespace) -> int:
    from lwail.data.store import dataset_folders, datasets_root, verify_local

    local = dataset_folders()
    if args.dataset_id is not None and args.dataset_id not in local:
        known = ", ".join(local) or "none"
        raise UserError(f"unknown dataset {args.dataset_id}; local datasets: {known}")
    ids = [args.dataset_id] if args.dataset_id else local
    if not ids:
        print(f"no datasets under {datasets_root()}")
    failed = []
    for dataset_id in ids:
        try:
            checked = verify_local(dataset_id)
        except UserError as exc:
            print(exc)
            failed.append(dataset_id)
            continue
        print(f"{dataset_id}: {'ok' if checked else 'no checksum (not made by this lwail)'}")
    if failed:
        raise UserError(f"{len(failed)} of {len(ids)} datasets failed: {', '.join(failed)}")
    return 0
