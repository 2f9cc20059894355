"""`lwail demo` (`make demo`): the whole pipeline on Hopper in minutes, offline.

1. a small random dataset, the task-agnostic data ICVF learns from;
2. one expert demonstration, recorded from the bundled TD3 expert
   (`lwail/bundled/experts/hopper-td3.pt`);
3. a short ICVF pretraining on that random data, which LWAIL's `auto` encoder then finds;
4. the `demo` suite (LWAIL, BC and GAIL, two seeds) through the runner's Ray executor;
5. the same three methods at smoke scale, whose curves demo.json records (`smoke_curves`);
6. the demo report: Markdown, PDF and figures, the demo's curves drawn over the committed
   quick-scale runs of the same methods on Hopper (`results/quick/`).

Data and encoders live in a private home (`.cache/demo/`), so the demo neither reads nor
alters the user's datasets, and works on a machine that has downloaded nothing. A rerun keeps
what is complete (datasets, encoder, runs) and rebuilds the report.

The demo's own process runs its torch work (the expert's episode, the ICVF) on DEMO_THREADS
threads, and each run holds one CPU and one thread (the runner's default), so that the numbers
and the time do not hang on the machine's core count or on what else runs on it.
"""

from __future__ import annotations

import csv
import io
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lwail.errors import UserError
from lwail.paths import cache_dir, data_home, package_file

if TYPE_CHECKING:
    from lwail.experiments.suites import Suite
    from lwail.tasks import Task

BUNDLED_EXPERT = package_file("bundled", "experts", "hopper-td3.pt")
DEMO_SUITE = "demo"
DEMO_THREADS = 1
"""Torch threads of the demo's own process. An ICVF's weights are the same on one thread as on
two (tests/test_demo.py); its time is not: on this project's 2-core machine, with two training
runs holding the cores, 200 steps of the demo's ICVF took 17 s on one thread and 405 s on two."""
SMOKE_SCALE, SMOKE_SEED = "smoke", 0
"""The runs of `smoke_curves`: seconds each, and enough to show any change to what they compute."""


@dataclass(frozen=True)
class DemoConfig:
    """What the demo runs and where it writes; the budgets are the scale's."""

    scale: str = "demo"
    seeds: tuple[int, ...] = (0, 1)
    expert: Path = BUNDLED_EXPERT
    """A TD3 actor file (`lwail expert train`); one deterministic episode is the demonstration."""
    results: Path = Path("results/demo")
    """Run folders (`<results>/demo/<scale>/...`), `report/`, and `demo.json`: the step times,
    commit, machine and smoke curves of the last invocation that trained runs."""
    context: Path = Path("results/quick")
    """Committed quick-scale runs (a clone has them); those of the demo's methods on its task are
    drawn behind its curves, and say where they go after its 30k env steps."""
    home: Path = field(default_factory=lambda: cache_dir() / "demo")
    """The private data home: Minari datasets under `minari/`, encoders under `encoders/`."""
    executor: str = "ray"
    num_cpus: int | None = None


class Steps:
    """Prints each step as it starts and ends, with its time; keeps the times for demo.json."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.times: dict[str, float] = {}
        self.started = time.perf_counter()

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        print(f"[{len(self.times) + 1}/{self.total}] {name} ...", flush=True)
        start = time.perf_counter()
        yield
        self.times[name] = round(time.perf_counter() - start, 1)
        print(f"[{len(self.times)}/{self.total}] {name}: {self.times[name]:.1f} s", flush=True)

    @property
    def elapsed(self) -> float:
        return round(time.perf_counter() - self.started, 1)


def run_demo(config: DemoConfig) -> Path:
    """Run every step; returns the report's Markdown path. Raises UserError on bad input and
    when a trial failed (after the report of the others is written)."""
    from lwail.config import LWAILConfig, scaled
    from lwail.data.policies import load_policy
    from lwail.data.random import random_dataset
    from lwail.experiments.runner import run_trials
    from lwail.experiments.suites import load_suite, plan
    from lwail.io import check_writable_folder, write_json
    from lwail.report.build import build_report
    from lwail.runs import git_commit, machine, read_status
    from lwail.tasks import ICVF_STEPS, get_task
    from lwail.training.encoders import icvf_cache_path, icvf_steps, train_task_encoder

    if not config.expert.is_file():
        raise UserError(
            f"no expert policy at {config.expert}; the bundled one is {BUNDLED_EXPERT}, "
            "made by `lwail expert train hopper` (see lwail/bundled/experts/README.md)"
        )
    suite = load_suite(DEMO_SUITE)
    (task,) = (get_task(name) for name in suite.tasks)
    # The trials check their config when planned: bad seeds or scale fail before any work.
    trials = plan(suite, scale=config.scale, seeds=config.seeds, storage=config.results)
    # Its folders and the expert's shapes too, before the random dataset is made.
    check_writable_folder(config.home, "data home (--home)")
    check_writable_folder(config.results, "results folder (--results)")
    load_policy(str(config.expert), task, deterministic=True)
    encoder = scaled(LWAILConfig(task=task.name), config.scale)
    # A rerun that trains nothing keeps the measured record (demo.json), smoke curves included.
    untrained = [t for t in trials if (read_status(t.out) or {}).get("status") != "complete"]
    steps = Steps(total=6 if untrained else 5)
    # absolute: the trials, in Ray's workers, do not share this process's working directory
    with torch_threads(DEMO_THREADS), data_home(config.home.absolute()):
        with steps(f"random dataset ({encoder.random_dataset_size} steps of {task.name})"):
            size = encoder.random_dataset_size
            random_id = random_dataset(task, size=size, seed=0, progress=True)
        with steps(f"expert demonstration (1 episode of {config.expert.name})"):
            print(f"  {record_demonstration(task, config.expert)}")
        icvf = icvf_steps(encoder, task)
        with steps(f"ICVF pretraining ({icvf} steps on {random_id})"):
            path = icvf_cache_path(task, icvf, size, encoder.icvf)
            if not path.is_file():
                train_task_encoder(task, icvf, size, encoder.icvf, path)
            print(f"  encoder: {path}")
            print(
                f"  not a trained embedding: {icvf} ICVF steps check the pipeline; LWAIL's "
                f"encoder trains {ICVF_STEPS} (`lwail icvf check` tells them apart)"
            )
        with steps(f"{len(trials)} runs: {', '.join(r.label for r in suite.rows)} x seeds"):
            summary = run_trials(
                trials, storage=config.results, executor=config.executor, num_cpus=config.num_cpus
            )
        smoke: dict[str, list[list[float]]] = {}
        if untrained:
            with (
                steps(f"the same methods at {SMOKE_SCALE} scale, for demo.json's smoke_curves"),
                tempfile.TemporaryDirectory(prefix="lwail-demo-smoke-") as storage,
            ):
                smoke = smoke_curves(suite, Path(storage))
        with steps("report"):
            report = config.results / "report"
            context = config.context if config.context.is_dir() else None  # a clone has it
            built = build_report(config.results, report, DEMO_SUITE, context)
        record: dict[str, Any] = {
            "command": "lwail demo",
            "scale": config.scale,
            "seeds": list(config.seeds),
            "expert": str(config.expert),
            "commit": git_commit(),
            "machine": machine(),
            "steps_s": steps.times,
            "wall_time_s": steps.elapsed,
            "runs": summary["counts"],
        }
    if untrained:
        write_json(config.results / "demo.json", {**record, "smoke_curves": smoke})
    print(f"demo done in {steps.elapsed / 60:.1f} min; report: {built.markdown} ({built.pdf})")
    counts = summary["counts"]
    if counts["failed"] or counts["unfinished"]:
        raise UserError(
            f"{counts['failed']} demo runs failed and {counts['unfinished']} did not finish; "
            f"see {config.results / DEMO_SUITE / config.scale / 'summary.json'}"
        )
    return built.markdown


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block on `count` torch threads; the caller's count is restored after."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def smoke_curves(suite: Suite, storage: Path) -> dict[str, list[list[float]]]:
    """The suite's rows at smoke scale, seed 0, trained one after another into `storage` in the
    current data home (which holds the demo's expert dataset): each row's curve as
    [[step, return], ...]. A cheap fingerprint of what the training code computes: demo.json
    records it beside the measured runs and tests/test_demo.py recomputes it, so that a change
    to the numbers cannot leave the committed reference describing older code unnoticed."""
    from lwail.experiments.runner import run_trials
    from lwail.experiments.suites import plan

    trials = plan(suite, scale=SMOKE_SCALE, seeds=(SMOKE_SEED,), storage=storage)
    # Their progress lines are not kept: `storage` is a scratch folder, the numbers are returned.
    summary = run_trials(
        trials, storage=storage, executor="serial", reuse=False, stream=io.StringIO()
    )
    if summary["counts"]["complete"] != len(trials):
        reasons = "; ".join(f"{f['trial']}: {f['reason']}" for f in summary["failed"])
        raise UserError(
            f"the {SMOKE_SCALE}-scale runs did not all complete: {reasons or 'stopped'}"
        )
    curves = {}
    for trial in trials:
        with open(trial.out / "curve.csv", newline="") as handle:
            rows = csv.DictReader(handle)
            curves[trial.row] = [[int(r["step"]), float(r["return"])] for r in rows]
    return curves


def record_demonstration(task: Task, expert: Path) -> str:
    """The demo's expert dataset (`lwail/<task>/expert-v0` in the demo home): one deterministic
    episode of `expert`, recorded unless this expert's is already there."""
    from lwail.data.experts import record_expert
    from lwail.data.store import dataset_metadata, local_dataset_ids

    dataset_id = f"lwail/{task.name}/expert-v0"
    if dataset_id in local_dataset_ids():
        made = dataset_metadata(dataset_id).get("lwail", {})
        if made.get("policy") == str(expert):
            return f"kept {dataset_id}: return {made['mean_return']:.1f}"
    _, returns = record_expert(
        task, str(expert), episodes=1, deterministic=True, seed=0, overwrite=True
    )
    score = task.normalized_score(returns[0])
    return f"{dataset_id}: return {returns[0]:.1f} (normalized {score:.1f})"
