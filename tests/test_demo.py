"""`lwail demo`: its committed reference describes today's training code, and its numbers do
not hang on the thread count."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import torch

from lwail.config import LWAILConfig, scaled
from lwail.demo import (
    BUNDLED_EXPERT,
    DEMO_SUITE,
    record_demonstration,
    smoke_curves,
    torch_threads,
)
from lwail.experiments.suites import load_suite
from lwail.io import write_json, write_text
from lwail.paths import data_home
from lwail.report.build import build_report
from lwail.report.cells import with_settings
from lwail.report.context import after_budget, longer_runs
from lwail.report.frame import final_scores, load_results
from lwail.report.tables import Budget
from lwail.runs import machine
from lwail.tasks import get_task
from lwail.training.encoders import train_task_encoder

REPO = Path(__file__).resolve().parents[1]

REFERENCE = REPO / "results" / "demo-reference"
SAME_KERNELS = ("cpu", "cpu_simd", "torch", "libraries")
"""What decides a run's last bits besides the code: the CPU model's float kernels, the versions."""


def test_the_committed_demo_reference_is_of_todays_training_code(tmp_path: Path) -> None:
    """results/demo-reference/demo.json records the smoke-scale curves its `make demo` trained
    (`smoke_curves`); trained again here they must be the same to the last bit. A change to what
    the training code computes fails this until the reference is remade."""
    reference = json.loads((REFERENCE / "demo.json").read_text())
    made_on, here = reference["machine"], machine()
    if any(made_on.get(key) != here[key] for key in SAME_KERNELS):
        made = ", ".join(f"{key} {made_on.get(key)}" for key in SAME_KERNELS)
        pytest.skip(f"the reference's last bits are those of its machine ({made})")
    with data_home(tmp_path / "home"):
        record_demonstration(get_task("hopper"), BUNDLED_EXPERT)
        curves = smoke_curves(load_suite(DEMO_SUITE), tmp_path / "runs")
    recorded = reference["smoke_curves"]
    changed = sorted(row for row in {*curves, *recorded} if curves.get(row) != recorded.get(row))
    if changed:
        pytest.fail(
            f"results/demo-reference/ is stale: the smoke-scale curves of {', '.join(changed)} "
            f"differ from those of commit {reference['commit']}; run `make demo` and commit "
            "results/demo as results/demo-reference (README.md, 'The demo')",
            pytrace=False,
        )


ICVF_STEPS = 10
"""Each step runs every matrix product of the ICVF update, so a rounding that hangs on the
threads shows from the first; two threads on two busy cores take seconds a step."""


def test_an_icvf_is_the_same_on_one_thread_as_on_two(tmp_path: Path) -> None:
    """The demo's ICVF (its network and batch) trained with 1 and with 2 torch threads: the
    same saved weights and metadata, bit for bit, but for the wall time."""
    icvf = scaled(LWAILConfig(task="hopper"), "demo").icvf
    saved = {}
    with data_home(tmp_path):
        for threads in (1, 2):
            path = tmp_path / f"icvf-{threads}-threads.pt"
            with torch_threads(threads):
                assert torch.get_num_threads() == threads
                train_task_encoder(get_task("hopper"), ICVF_STEPS, 3000, icvf, path)
            saved[threads] = torch.load(path, weights_only=True)
    one, two = saved[1], saved[2]
    assert one["state_dict"].keys() == two["state_dict"].keys()
    for name, weights in one["state_dict"].items():
        assert weights.numpy().tobytes() == two["state_dict"][name].numpy().tobytes(), name
    # The log's training stats are the same bit for bit; the encoder check's numbers (an SVD, a
    # Jacobian) are measured with the threads' own reductions: the same to float rounding.
    logs = one["metadata"].pop("log"), two["metadata"].pop("log")
    for row_one, row_two in zip(*logs, strict=True):
        assert row_one.keys() == row_two.keys()
        for key, value in row_one.items():
            if key.startswith("icvf/") or key == "step":
                assert value == row_two[key], key
            elif key != "wall_time_s":
                assert value == pytest.approx(row_two[key], rel=1e-4), key
    del one["metadata"]["wall_time_s"], two["metadata"]["wall_time_s"]
    assert {**one, "state_dict": None} == {**two, "state_dict": None}


def write_run(
    root: Path,
    name: str,
    method: str,
    scale: str,
    curve: dict[int, float],
    status_steps: int | None = None,
    **config: Any,
) -> None:
    """A complete hopper run folder, seed 0, as lwail/runs.py writes it (the fields the report
    reads); a run at demo scale is the demo suite's row `name`."""
    folder = root / name / "hopper" / "seed0"
    budget = {"demo": 30_000, "quick": 200_000}[scale]
    labels = {"suite": DEMO_SUITE, "row": name, "scale": scale} if scale == "demo" else {}
    full = {"task": "hopper", "seed": 0, "scale": scale, "total_steps": budget, **config}
    write_json(folder / "config.json", {"method": method, "labels": labels, "config": full})
    rows = "".join(f"{step},{score}\n" for step, score in curve.items())
    write_text(folder / "curve.csv", "step,normalized_score\n" + rows)
    steps = {"steps": status_steps} if status_steps else {}
    write_json(folder / "status.json", {"status": "complete", **steps})


DEMO_BUDGET = Budget("demo", 30_000)
LWAIL_QUICK = [0, 5, 30, 40, 25, 15, 35, 60, 55, 70, 80]
"""LWAIL at quick scale, every 20k env steps: above BC's final score (20) from 40k, below it
at 80k-100k, above it for good from 120k; above GAIL's (50) for good from 140k."""


@pytest.fixture(scope="module")
def demo_and_quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A demo's runs (LWAIL, BC, GAIL at 30k) and a quick tree: the same three methods at 200k,
    and LWAIL with another critic input, whose curve must stay out of the demo's report."""
    demo, quick = tmp_path_factory.mktemp("demo"), tmp_path_factory.mktemp("quick")
    every_3k = range(0, 30_001, 3_000)
    write_run(demo, "LWAIL", "lwail", "demo", {step: step / 3_000 for step in every_3k})
    write_run(demo, "BC", "bc", "demo", {0: 1.0, 150: 30.0, 300: 40.0}, status_steps=300)
    write_run(demo, "GAIL", "gail", "demo", {step: 3.0 for step in every_3k})
    every_20k = range(0, 200_001, 20_000)
    write_run(quick, "lwail", "lwail", "quick", dict(zip(every_20k, LWAIL_QUICK, strict=True)))
    write_run(quick, "bc", "bc", "quick", {0: 1, 100: 19, 200: 20, 300: 21}, status_steps=300)
    write_run(quick, "gail", "gail", "quick", {0: 2, 100_000: 49, 150_000: 50, 200_000: 51})
    difference = {"critic": {"input_form": "difference"}}
    write_run(quick, "lwail-difference", "lwail", "quick", {s: 99 for s in every_20k}, **difference)
    return demo, quick


def test_after_30k_steps_names_where_lwail_passes_each_baseline_for_good(
    demo_and_quick: tuple[Path, Path],
) -> None:
    demo, quick = demo_and_quick
    mine = with_settings(final_scores(load_results(demo)))
    longer = longer_runs(load_results(quick), mine, DEMO_BUDGET)
    assert sorted(longer["run"].unique()) == [f"{m}/hopper/seed0" for m in ("bc", "gail", "lwail")]
    assert after_budget(longer, "LWAIL", DEMO_BUDGET) == (
        "After 30k env steps: in the quick-scale runs of these methods on hopper (200k env "
        "steps, seed 0), LWAIL goes from 5.0 at 20k to a final score of 68.3; it is above BC's "
        "final score (20.0) for good from 120k env steps, and above GAIL's final score (50.0) "
        "for good from 140k env steps."
    )
    assert after_budget(longer, "BC", DEMO_BUDGET) == ""  # its steps are gradient batches


def test_the_demo_report_draws_its_curves_over_the_longer_runs(
    demo_and_quick: tuple[Path, Path], tmp_path: Path
) -> None:
    demo, quick = demo_and_quick
    built = build_report(demo, tmp_path, DEMO_SUITE, context=quick)
    figure = tmp_path / "figures" / "demo-demo-curves.png"
    assert figure in built.figures and figure.stat().st_size > 0
    markdown = built.markdown.read_text()
    caption = markdown[markdown.index("![demo-demo-curves]") :].split("\n\n")[1]
    assert "Dashed, behind them" in caption and "lwail/hopper/seed0" in caption
    assert "lwail-difference" not in caption
    assert "above GAIL's final score (50.0) for good from 140k env steps" in markdown
