"""The `lwail` command: envs, data, icvf, expert, train, methods, suite, report, demo.

Bad input of any kind ends in one line `lwail: error: ...` on stderr and exit status 2, before
anything is written. A run that started and then failed (it diverged, the disk filled)
ends in one line too, exit status 1: its folder says `failed` and why, its log has the traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import importlib.util
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from lwail import catalog
from lwail.errors import RunFailed, UserError, no_space
from lwail.experiments import registry
from lwail.parsing import (
    budget,
    device,
    parse_set,
    path_name,
    path_text,
    positive_int,
    resolve_device,
    seed,
    seed_range,
    threads,
)


class HelpFormatter(argparse.HelpFormatter):
    """argparse's help, with "(default: X)" after an option's help where the help does not
    already say it and the default is a value (not None, False or empty) of an option that
    takes one."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text, default = action.help or "", action.default
        unstated = default is None or default is False or default == []
        # a flag (--stochastic) takes no value: its dest's default is no default of the flag's
        flag = action.nargs == 0
        if not action.option_strings or default is argparse.SUPPRESS or unstated or flag:
            return action.help
        return text if "default" in text else f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (`lwail: error: ...`), exit status 2, and the
    help states the defaults (`HelpFormatter`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def trajectories(text: str) -> int | None:
    return None if text == "all" else positive_int(text)


def encoder(text: str) -> str:
    """An encoder's name, or the path of a saved phi file."""
    if text in catalog.ENCODERS or Path(text).is_file():
        return text
    raise argparse.ArgumentTypeError(
        f"expected {', '.join(catalog.ENCODERS)} or a saved phi's PATH; {text} does not exist"
    )


def cmd_envs(args: argparse.Namespace) -> int:
    print(
        f"{'task':<22}{'env id':<22}{'obs':>5}{'act':>5}{'steps':>7}{'ref min':>13}{'ref max':>11}"
    )
    for task in catalog.task_listings():
        print(
            f"{task.name:<22}{task.env_id:<22}{task.obs_dim:>5}{task.act_dim:>5}"
            f"{task.max_episode_steps:>7}{task.ref_min_score:>13.2f}{task.ref_max_score:>11.2f}"
        )
    return 0


def cmd_methods(args: argparse.Namespace) -> int:
    if args.show is None:
        for listing in registry.method_listings():
            batches = " [--seeds: in one process]" if listing.batched else ""
            print(f"{listing.name:<16}{listing.description}{batches}")
        return 0
    from lwail.experiments.config_docs import describe

    method = registry.get_method(args.show)
    config = method.config("paper")
    print(f"{method.name}: {method.description}")
    print(f"{method.config_class.__name__}, at the paper scale (set a field: --set KEY=VALUE)")
    for row in describe(config):
        print(f"{row.key}: {row.type} = {row.value}")
        if row.doc:
            print(f"    {row.doc}")
    return 0


TRAIN_OPTIONS = {
    "task": "--task",
    "seed": "--seed or --seeds",
    "scale": "--scale",
    "device": "--device",
    "total_steps": "--steps",
    "encoder": "--encoder",
    "expert_dataset": "--expert-dataset",
    "num_trajectories": "--trajectories",
    "subsample": "--subsample",
    "encoder_check": "--allow-untrained-encoder",
}
"""Config fields that have their own `lwail train` option: the option's value is the one
checked (a task name, a scale's budgets), so `--set` may not set them."""
EXPERT_OPTIONS = {
    "task": "the TASK argument",
    "seed": "--seed",
    "scale": "--scale",
    "device": "--device",
    "total_steps": "--steps",
}
"""The same for `lwail expert train`."""


def set_overrides(items: list[str], config: Any, options: dict[str, str]) -> dict[str, Any]:
    """`--set KEY=VALUE` overrides of `config`, refusing the fields `options` sets."""
    overrides = parse_set(items, config)
    for key in overrides:
        if key in options:
            raise UserError(f"--set {key}: give it with {options[key]}, not --set")
    return overrides


def train_fields(args: argparse.Namespace) -> dict[str, object]:
    """The config fields the train options set (only those given)."""
    fields: dict[str, object] = {
        "task": args.task,
        "seed": args.seed,
        "device": resolve_device(args.device),
    }
    if args.steps is not None:
        fields["total_steps"] = args.steps
    if args.encoder is not None:
        fields["encoder"] = args.encoder
    if args.expert_dataset is not None:
        fields["expert_dataset"] = args.expert_dataset
    if args.trajectories != 1:
        fields["num_trajectories"] = args.trajectories
    if args.subsample is not None:
        fields["subsample"] = args.subsample
    if args.allow_untrained_encoder:
        fields["encoder_check"] = "record"
    return fields


def cmd_train(args: argparse.Namespace) -> int:
    import dataclasses

    from lwail.methods import run_method, run_method_seeds
    from lwail.tasks import get_task

    method = registry.get_method(args.method)
    get_task(args.task)
    fields = train_fields(args)
    known = {f.name for f in dataclasses.fields(method.config_class)}
    for field, option in (("encoder", "--encoder"), ("encoder_check", "--allow-untrained-encoder")):
        if field in fields and field not in known:
            raise UserError(f"method {method.name} takes no {option}")
    for field in ("expert_dataset", "num_trajectories", "subsample"):
        if field in fields and not method.demonstrations:
            raise UserError(
                f"method {method.name} learns from the true reward, not from expert data: it "
                f"takes no {TRAIN_OPTIONS[field]}"
            )
    config = method.config(args.scale, **fields)
    config = method.config(args.scale, **fields, **set_overrides(args.set, config, TRAIN_OPTIONS))
    apply_threads(args)
    if args.seeds is not None and args.seed != 0:
        raise UserError("pass --seed N or --seeds RANGE, not both")
    with tracked(args):
        if args.seeds is not None:
            configs = [dataclasses.replace(config, seed=s) for s in args.seeds]
            outs = [Path(args.out) / f"seed{s}" for s in args.seeds] if args.out else None
            for out in run_method_seeds(method, configs, outs, force=args.force):
                print(f"run complete: {out}")
            return 0
        out = run_method(
            method,
            config,
            Path(args.out) if args.out else None,
            force=args.force,
            keep_checkpoint=args.keep_checkpoint,
        )
    print(f"run complete: {out}")
    return 0


def cmd_expert_train(args: argparse.Namespace) -> int:
    from lwail.io import check_writable_file, check_writable_folder
    from lwail.paths import cache_dir
    from lwail.runs import default_run_dir
    from lwail.tasks import get_task
    from lwail.training.expert_training import train_expert

    get_task(args.task)
    method = registry.get_method("td3")
    fields: dict[str, Any] = {
        "task": args.task,
        "seed": args.seed,
        "device": resolve_device(args.device),
    }
    if args.steps is not None:
        fields["total_steps"] = args.steps
    config = method.config(args.scale, **fields)
    config = method.config(args.scale, **fields, **set_overrides(args.set, config, EXPERT_OPTIONS))
    apply_threads(args)
    out = Path(args.out) if args.out else cache_dir() / "experts" / f"{args.task}-td3.pt"
    if out.suffix != ".pt":
        raise UserError(f"--out must end in .pt (a weights-only policy file), got {out}")
    command = "lwail " + " ".join(sys.argv[1:])
    run_dir = default_run_dir(config.scale, "expert-td3", config.task, config.seed)
    check_writable_file(out, "policy file (--out)")  # before the budget is trained, not after
    check_writable_folder(run_dir, "run folder")
    with tracked(args):
        train_expert(config, run_dir, out, command)
    print(f"expert policy saved: {out} (run: {run_dir})")
    return 0


def cmd_icvf_train(args: argparse.Namespace) -> int:
    from lwail.config import LWAILConfig, check_icvf_dataset, scaled
    from lwail.io import check_writable_file
    from lwail.memory import check_fits, icvf_parts
    from lwail.tasks import get_task
    from lwail.training.encoders import checked_now, icvf_cache_path, icvf_steps, train_task_encoder

    task = get_task(args.task)
    device = resolve_device(args.device)
    config = scaled(LWAILConfig(), args.scale)
    steps = args.steps or icvf_steps(config, task)
    size = args.dataset_size or config.random_dataset_size
    out = Path(args.out) if args.out else icvf_cache_path(task, steps, size, config.icvf)
    check_icvf_dataset(size, config.icvf, "--dataset-size")
    check_fits(f"ICVF on {size} random transitions", icvf_parts(task, size), device)
    check_writable_file(out, "encoder file (--out)")
    if out.exists() and not args.force:
        raise UserError(f"{out} exists; pass --force to retrain or --out elsewhere")
    apply_threads(args)
    train_task_encoder(
        task,
        steps,
        size,
        config.icvf,
        out,
        device,
        args.seed,
        checkpoint_every=args.checkpoint_every,
    )
    print(f"encoder saved: {out}")
    if args.check:  # what a run on it will ask first: is it a trained embedding?
        print(check_table(checked_now(out, task, size)))
    return 0


def cmd_icvf_check(args: argparse.Namespace) -> int:
    from lwail.io import check_writable_file, write_json
    from lwail.tasks import get_task
    from lwail.training.encoders import check_encoder, check_path

    task = get_task(args.task)
    path = Path(args.encoder)
    if args.write:
        check_writable_file(check_path(path), "check record (--no-write skips it)")
    apply_threads(args)
    record = check_encoder(path, task, args.dataset_size)
    print(check_table(record))
    if args.write:
        write_json(check_path(path), record)
        print(f"check written: {check_path(path)}")
    return 0 if record["passes"] else 1


def check_table(record: dict[str, Any]) -> str:
    """The check as a short table and a verdict line."""
    data = record["random_dataset"] + (
        f", {record['expert_dataset']}"
        if record["expert_dataset"]
        else ", no expert data: no reward probe"
    )
    lines = [f"encoder check of {record['encoder']} on {record['task']} ({data})"]
    bounds = {t.split()[0]: " ".join(t.split()[1:]) for t in record["thresholds"]}
    for key, value in record["numbers"].items():
        lines.append(f"  {key:<22} {value:>9.3f}   {bounds.get(key, '')}")
    if record["passes"]:
        lines.append("verdict: a trained embedding (passes every threshold measured)")
    else:
        lines.append(f"verdict: NOT a trained embedding (fails {', '.join(record['failed'])})")
    return "\n".join(lines)


def cmd_demo(args: argparse.Namespace) -> int:
    from lwail.demo import DemoConfig, run_demo

    fields = {k: getattr(args, k) for k in ("scale", "seeds", "expert", "results", "home")}
    config = DemoConfig(
        **{k: v for k, v in fields.items() if v is not None},
        executor=args.executor,
        num_cpus=args.num_cpus,
    )
    run_demo(config)
    return 0


def add_budget_options(parser: argparse.ArgumentParser) -> None:
    """--seed, --scale, --steps, --device: what every training command takes."""
    parser.add_argument("--seed", type=seed, default=0, help="the run's seed, an integer >= 0")
    parser.add_argument(
        "--scale",
        default="paper",
        choices=catalog.SCALES,
        help="the budgets: the paper's, quick (about an hour on 2 cores), demo (minutes), "
        "smoke (seconds, for tests)",
    )
    parser.add_argument(
        "--steps", type=budget, help="steps, overriding the scale's (default: the scale's)"
    )
    parser.add_argument(
        "--device",
        type=device,
        default="cpu",
        help="cpu | cuda | cuda:N | auto: cuda when torch sees a GPU, else cpu",
    )


def add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any config field, dotted for nested ones (e.g. critic.input_form=difference); "
        "repeatable; `lwail methods --show METHOD` lists them and their defaults",
    )
    parser.add_argument(
        "--threads",
        type=threads,
        default=1,
        help="torch CPU threads (default 1, as RL Zoo runs: a second thread buys little for "
        "256-wide MLPs and costs a second job its core)",
    )
    parser.add_argument(
        "--track",
        action="store_true",
        help="log the run to Weights & Biases too (needs `pip install wandb`; offline by "
        "default: `wandb sync RUN/wandb/offline-run-*` uploads it)",
    )
    parser.add_argument(
        "--wandb-project", default="lwail", help="the Weights & Biases project of --track"
    )
    parser.add_argument(
        "--wandb-mode",
        default="offline",
        choices=["offline", "online"],
        help="offline: files in the run folder; online: sent as the run goes (needs a login)",
    )


def apply_threads(args: argparse.Namespace) -> None:
    import torch

    torch.set_num_threads(args.threads)


def tracked(args: argparse.Namespace) -> contextlib.AbstractContextManager[None]:
    """The runs' context: sent to Weights & Biases with --track (`lwail.runs.tracking`)."""
    if not args.track:
        return contextlib.nullcontext()
    from lwail.runs import WANDB_MISSING, Tracking, tracking

    if importlib.util.find_spec("wandb") is None:
        raise UserError(WANDB_MISSING)
    return tracking(Tracking(args.wandb_project, args.wandb_mode))


def build_parser() -> argparse.ArgumentParser:
    # names from the catalog: building the parser imports no method, env or torch
    method_names, task_names = registry.method_names(), catalog.task_names()
    methods, tasks = ", ".join(method_names), ", ".join(task_names)
    parser = Parser(prog="lwail", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {importlib.metadata.version('lwail')}"
    )
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    commands.add_parser("envs", help="list the tasks").set_defaults(func=cmd_envs)
    methods_parser = commands.add_parser("methods", help="list the methods, or one's config")
    methods_parser.add_argument(
        "--show",
        metavar="NAME",
        choices=method_names,
        help=f"the config fields of method NAME with type, paper-scale default and doc: {methods}",
    )
    methods_parser.set_defaults(func=cmd_methods)
    demo = commands.add_parser(
        "demo", help="the whole pipeline on hopper in minutes (random data, expert, ICVF, runs)"
    )
    demo.add_argument("--scale", choices=catalog.SCALES, help="the runs' budgets (default demo)")
    demo.add_argument("--seeds", type=seed_range, help="e.g. 0-1 (default 0-1)")
    demo.add_argument(
        "--expert", type=path_name, help="TD3 actor .pt (default: the bundled hopper-td3.pt)"
    )
    demo.add_argument(
        "--results", type=path_name, help="run folders and report (default results/demo)"
    )
    demo.add_argument("--home", type=path_name, help="the demo's data home (default .cache/demo)")
    demo.add_argument(
        "--executor",
        default="ray",
        choices=["ray", "serial"],
        help="ray: the runs as Ray Tune trials; serial: one by one in this process",
    )
    demo.add_argument(
        "--num-cpus",
        type=positive_int,
        help="CPUs of the local Ray instance (default: Ray's, the machine's)",
    )
    demo.set_defaults(func=cmd_demo)

    train = commands.add_parser("train", help="train one method on one task and seed")
    train.add_argument("method", metavar="METHOD", choices=method_names, help=f"one of: {methods}")
    train.add_argument(
        "--task", metavar="TASK", default="hopper", choices=task_names, help=f"one of: {tasks}"
    )
    add_budget_options(train)
    train.add_argument(
        "--seeds",
        type=seed_range,
        help="several seeds in one process, TD3 updates stacked (e.g. 0-4; TD3-based methods); "
        "--out DIR then holds DIR/seedN (default: --seed's one)",
    )
    train.add_argument(
        "--out", type=path_text, help="the run folder (default results/SCALE/METHOD/TASK/seedN)"
    )
    train.add_argument(
        "--encoder",
        type=encoder,
        metavar="ENCODER",
        help=f"{' | '.join(catalog.ENCODERS)} | PATH to a saved phi (LWAIL variants; "
        "default: the method's)",
    )
    train.add_argument(
        "--allow-untrained-encoder",
        action="store_true",
        help="run on an ICVF phi that fails `lwail icvf check` (an ablation on purpose); by "
        "default such an encoder is refused at quick and paper scale",
    )
    train.add_argument(
        "--expert-dataset",
        help="Minari dataset id of the expert data (default: the task's local one, else Minari's)",
    )
    train.add_argument(
        "--trajectories", type=trajectories, default=1, help="expert trajectories: N or all"
    )
    train.add_argument("--subsample", type=positive_int, help="keep 1 expert pair in N (default 1)")
    train.add_argument(
        "--force",
        action="store_true",
        help="start over, replacing the folder's run (kept until the new one completes)",
    )
    train.add_argument(
        "--keep-checkpoint",
        action="store_true",
        help="keep checkpoint.pt when the run completes (one --seed; deleted by default)",
    )
    add_common(train)
    train.set_defaults(func=cmd_train)

    expert = commands.add_parser("expert", help="expert policies").add_subparsers(
        dest="expert_command", required=True, parser_class=Parser
    )
    expert_train = expert.add_parser("train", help="train a TD3 expert on the true reward")
    expert_train.add_argument("task", metavar="TASK", choices=task_names, help=f"one of: {tasks}")
    add_budget_options(expert_train)
    expert_train.add_argument(
        "--out", type=path_text, help="policy file (default .cache/experts/TASK-td3.pt)"
    )
    add_common(expert_train)
    expert_train.set_defaults(func=cmd_expert_train)

    icvf = commands.add_parser("icvf", help="ICVF encoders").add_subparsers(
        dest="icvf_command", required=True, parser_class=Parser
    )
    icvf_train = icvf.add_parser("train", help="train phi on the task's random dataset")
    icvf_train.add_argument("task", help=f"one of: {tasks}")
    add_budget_options(icvf_train)
    icvf_train.add_argument(
        "--dataset-size",
        type=budget,
        help="random transitions it trains on (default: the scale's, 1M at paper)",
    )
    icvf_train.add_argument(
        "--out", type=path_text, help="where to save phi (default: the cache `auto` reads)"
    )
    icvf_train.add_argument("--force", action="store_true", help="replace an existing phi file")
    icvf_train.add_argument(
        "--no-check",
        dest="check",
        action="store_false",
        help="skip the encoder check at the end (by default it runs, as `lwail icvf check`, and "
        "its record is written beside the encoder)",
    )
    icvf_train.add_argument(
        "--checkpoint-every",
        type=budget,
        default=5000,
        help="steps between checkpoints beside --out, from which the same command resumes "
        "(default 5000)",
    )
    icvf_train.add_argument(
        "--threads",
        type=threads,
        default=1,
        help="torch CPU threads (default 1: a step's matmuls gain little from a second core, "
        "which a second encoder uses better)",
    )
    icvf_train.set_defaults(func=cmd_icvf_train)
    icvf_check = icvf.add_parser(
        "check", help="tell a trained ICVF embedding from an untrained one (exit 1 if untrained)"
    )
    icvf_check.add_argument(
        "encoder", type=path_text, help="a saved phi: ours or the authors' state dict"
    )
    icvf_check.add_argument("--task", required=True, help=f"one of: {tasks}")
    icvf_check.add_argument(
        "--dataset-size",
        type=budget,
        default=1_000_000,
        help="the random dataset it measures on, `lwail data random TASK --size N` (default 1M)",
    )
    icvf_check.add_argument(
        "--no-write",
        dest="write",
        action="store_false",
        help="print only (default: also write <encoder>.check.json beside it)",
    )
    icvf_check.add_argument("--threads", type=threads, default=1, help="torch CPU threads")
    icvf_check.set_defaults(func=cmd_icvf_check)

    from lwail.data.data_cli import register as register_data

    register_data(commands)
    from lwail.report.report_cli import register as register_report

    register_report(commands)
    from lwail.experiments.suite_cli import register as register_suite

    register_suite(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        # the parser lists the methods and tasks, a plugin's among them
        args = build_parser().parse_args(argv)
        code = int(args.func(args))
        sys.stdout.flush()  # a reader that left (`| head`) shows here, not at Python's exit
        return code
    except BrokenPipeError:
        # Python's advice: point stdout at devnull, so its flush at exit finds nothing to write
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except UserError as exc:
        # one line even where a library's message inside it has several
        print(f"lwail: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except RunFailed as exc:  # the run's folder says why; its log has the traceback
        from lwail.progress import close_all

        close_all()
        print(f"lwail: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # a full disk, whichever command found it
        full = no_space(exc)
        if full is None:
            raise
        from lwail.progress import close_all

        close_all()
        print(f"lwail: error: {full}; free some space and run it again", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
