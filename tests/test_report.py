"""The report: small results trees of fake runs with known numbers -> frame, cells, verdicts,
REPORT.md, REPORT.pdf and the CSVs.

The main tree holds complete runs at quick scale: LWAIL on hopper over 3 seeds labelled Table 5
(they also fill row 1 of Tables 4, 6, 7 and 8 and Figures 8-9), LWAIL on halfcheetah made
outside a suite, TD3 on Table 10's five columns, No Embedding for Figure 9, Table 9's mismatched
LWAIL, LWAIL with the release's difference input (it fills no paper cell), BC, a maze2d run with
a saved critic; and runs that must be skipped: one interrupted (running, no process holds it),
one failed, one without status.json, one with a corrupt curve.csv, one with a corrupt
config.json. The files are written the way lwail/runs.py writes them.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from lwail.io import write_json, write_text
from lwail.report.build import build_report
from lwail.report.cells import cell_matches, one_per_seed, paper_grids, with_settings
from lwail.report.frame import COLUMNS, FINAL_EVALS, final_scores, load_results, skipped
from lwail.report.paper import AVERAGE, paper_tables
from lwail.report.provenance import runs_grid
from lwail.report.stats import aggregate, iqm_interval
from lwail.report.tables import (
    Budget,
    Cell,
    cell_lines,
    has_iqm,
    iqm_grid,
    paper_spec,
    table_cells,
)

EVALUATIONS = 5
"""A fixture run's evaluations, evenly spread from step 0 to its budget (a curve that stops
short of it is not counted)."""
LWAIL_HOPPER = (100.0, 110.0, 120.0)
"""Final scores of LWAIL on hopper, seeds 0-2: mean 110, sample std 10."""
MAZE10 = paper_grids()["table10"].tasks[-1]
"""Table 10's Maze2D column, as its suite names the task."""
ANT = paper_grids()["table4"].tasks[3]
"""The Ant column's task, as the suites name it (27 dims: docs/algorithm.md)."""
TD3 = {"hopper": 90.0, "halfcheetah": 70.0, "walker2d": 80.0, ANT: 60.0, MAZE10: 100.0}
BUDGETS = {"quick": 200_000, "paper": 1_000_000}
QUICK = Budget("quick", BUDGETS["quick"])
PAPER = Budget("paper", BUDGETS["paper"])


def curve_csv(final: float, budget: int, pseudo: bool = False) -> str:
    """Five evaluations whose last three are final - 1, final, final + 1 (so the final score,
    their mean, is `final`), and an earlier one that is not; rewards rising with them."""
    scores = [0.0, final / 2, final - 1, final, final + 1]
    steps = [budget * i // (EVALUATIONS - 1) for i in range(EVALUATIONS)]
    rows = []
    for i, (step, score) in enumerate(zip(steps, scores, strict=True)):
        row = {
            "step": step,
            "return": score * 30,
            "return_std": 1.0,
            "normalized_score": score,
            "normalized_score_std": 0.5,
            "episode_length": 1000,
            "true_reward_per_step": 1.0 + i,
        }
        if pseudo:
            row |= {"pseudo_reward": 0.4 + 0.1 * i, "pseudo_reward_raw": 0.2 * i - 0.3}
        rows.append({**row, "wall_time_s": 1.0 + i})
    header = ",".join(rows[0])
    return "\n".join([header, *(",".join(str(v) for v in r.values()) for r in rows)]) + "\n"


def write_run(
    root: Path,
    suite: str | None,
    row: str,
    method: str,
    task: str,
    seed: int,
    final: float,
    status: dict[str, Any] | None = None,
    scale: str = "quick",
    record: dict[str, Any] | None = None,
    **config: Any,
) -> Path:
    """A run folder as lwail/runs.py writes it. Only some config fields are written, as an
    older run records fewer: the missing ones count as the method's defaults."""
    folder = root / (suite or "plain") / row.replace(" ", "-") / task / f"seed{seed}"
    labels = {"suite": suite, "row": row, "scale": scale} if suite else {}
    steps = BUDGETS[scale]
    full = {"task": task, "seed": seed, "scale": scale, "total_steps": steps, "device": "cpu"}
    machine = {"host": "vm", "torch": "2.13.0+cpu", "python": "3.11.7", "threads": 1}
    write_json(
        folder / "config.json",
        {
            "method": method,
            "labels": labels,
            "config": full | config,
            "machine": machine,
            "commit": "abc1234-dirty",
            **(record or {}),
        },
    )
    write_text(folder / "curve.csv", curve_csv(final, steps, pseudo=method.startswith("lwail")))
    write_json(folder / "status.json", status or {"status": "complete", "wall_time_s": 60.0})
    return folder


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tree(tmp_path_factory.mktemp("results"))


def build_tree(root: Path) -> Path:
    """The fake results tree described at the top."""
    for seed, final in enumerate(LWAIL_HOPPER):
        write_run(root, "table5", "LWAIL", "lwail", "hopper", seed, final, encoder="auto")
    write_run(root, None, "lwail", "lwail", "halfcheetah", 0, 80.0, expert_score=95.0)
    for task, final in TD3.items():
        write_run(root, "table10", "TD3", "td3", task, 0, final)
    write_run(root, "figure9", "No Embedding", "lwail-noemb", "hopper", 0, 50.0, encoder="none")
    mismatch = {"encoder": "auto", "expert_dataset": "lwail/halfcheetah-mismatch/expert-v0"}
    write_run(root, "table9", "LWAIL", "lwail", "halfcheetah", 0, 24.0, **mismatch)
    difference = {"critic": {"input_form": "difference"}}
    write_run(
        root, "evidence", "LWAIL (difference input)", "lwail", "hopper", 0, 70.0, **difference
    )
    write_run(root, None, "bc", "bc", "hopper", 0, 30.0)
    running = {"status": "running", "wall_time_s": 1.0}
    write_run(root, "table5", "PW-DICE", "lwail-pwdice", "hopper", 0, 1.0, running)
    failed = {"status": "failed", "reason": "diverged: critic/loss became nan\ntraceback"}
    write_run(root, "table5", "CURL", "lwail-curl", "ant", 0, 1.0, failed)
    corrupt = write_run(root, "table5", "CURL", "lwail-curl", "hopper", 0, 1.0)
    (corrupt / "curve.csv").write_bytes(b'step,normalized_score\n0,"unclosed\n\x00\xff')
    half = write_run(root, "table5", "CURL", "lwail-curl", "walker2d", 0, 1.0)
    (half / "status.json").unlink()
    broken = write_run(root, "table5", "CURL", "lwail-curl", "halfcheetah", 0, 1.0)
    (broken / "config.json").write_text('{"method": "lwail-curl", "con')
    write_maze_run(root)
    return root


def write_maze_run(root: Path) -> Path:
    """A maze2d LWAIL run on raw states that saved its critic (as lwail.rl.rewards does)."""
    import torch

    from lwail.rl.critic import Critic

    critic = {"hidden": [8, 8], "input_form": "concat"}
    folder = write_run(
        root, "maze", "LWAIL", "lwail", "maze2d-medium", 0, 90.0, encoder="none", critic=critic
    )
    torch.manual_seed(0)
    torch.save(Critic(4, hidden=(8, 8)).state_dict(), folder / "critic.pt")
    return folder


@pytest.fixture(scope="module")
def report(results: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report")
    build_report(results, out)
    return out


def filled_cells(root: Path) -> pd.DataFrame:
    return one_per_seed(cell_matches(with_settings(final_scores(load_results(root)))))


def table_cell(markdown: str, title: str, row: str, column: str) -> list[str]:
    """The lines of cell (row, column) of the first Markdown table after a bold line that
    starts with `title`."""
    block = markdown.split(f"**{title}")[1].split("\n\n")[1]
    lines = [line.strip("|").split(" | ") for line in block.strip().splitlines()]
    header = [h.strip() for h in lines[0]]
    body = {cells[0].strip(): cells for cells in lines[2:]}
    return body[row][header.index(column)].strip().split("<br>")


# The frame: runs, final scores, skip reasons


def test_frame_is_tidy_and_the_final_score_is_the_mean_of_the_last_3(results: Path) -> None:
    assert FINAL_EVALS == 3
    frame = load_results(results)
    assert list(frame.columns) == list(COLUMNS)
    scores = final_scores(frame)
    assert len(scores) == 3 + 1 + len(TD3) + 1 + 1 + 1 + 1 + 1
    lwail = scores[(scores["suite"] == "table5") & (scores["column"] == "hopper")]
    assert sorted(lwail["final"]) == pytest.approx(LWAIL_HOPPER)  # not the last evaluation
    assert set(lwail["final_step"]) == {200_000} and set(lwail["evaluations"]) == {5}
    assert lwail["r_pseudo_reward"].tolist() == pytest.approx([1.0] * 3)
    assert set(lwail["budget"]) == {200_000} and set(lwail["wall_s"]) == {60.0}
    assert scores[scores["task"].str.startswith("maze2d")]["column"].tolist() == ["maze2d"] * 2


def test_skipped_runs_are_named_with_their_reason(results: Path) -> None:
    runs = skipped(load_results(results)).set_index("run")["reason"]
    assert len(runs) == 5
    # status.json says running, but no process holds the folder: it was interrupted
    assert runs["table5/PW-DICE/hopper/seed0"].startswith("interrupted")
    assert runs["table5/CURL/ant/seed0"] == "failed: diverged: critic/loss became nan"
    assert runs["table5/CURL/hopper/seed0"].startswith("curve.csv")
    assert "no status.json" in runs["table5/CURL/walker2d/seed0"]
    assert runs["table5/CURL/halfcheetah/seed0"].startswith("config.json unreadable")


# Cells from runs, not from suite labels


def cells_of(filled: pd.DataFrame, run: str) -> set[tuple[str, str, str]]:
    mine = filled[filled["run"] == run]
    return set(zip(mine["suite"], mine["row"], mine["column"], strict=True))


def test_a_run_fills_every_cell_its_method_task_and_options_match(results: Path) -> None:
    filled = filled_cells(results)
    default = {
        ("table4", "1 trajectory", "hopper"),
        ("table5", "LWAIL", "hopper"),
        ("table6", "LWAIL", "hopper"),
        ("table7", "LWAIL+TD3 (original)", "hopper"),
        ("table8", "LWAIL", "hopper"),
        ("figure8", "LWAIL", "hopper"),
        ("figure9", "LWAIL", "hopper"),
    }
    # labelled Table 5, it fills row 1 of Tables 4-8 and Figures 8-9 all the same
    assert cells_of(filled, "table5/LWAIL/hopper/seed0") == default
    # made outside any suite: the same cells, on its task
    halfcheetah = {(s, r, "halfcheetah") for s, r, _ in default}
    assert cells_of(filled, "plain/lwail/halfcheetah/seed0") == halfcheetah
    assert cells_of(filled, "table9/LWAIL/halfcheetah/seed0") == {
        ("table9", "LWAIL", "halfcheetah")
    }  # the mismatched expert data is Table 9's option, and no other row's
    assert cells_of(filled, "figure9/No-Embedding/hopper/seed0") == {
        ("table5", "No Embedding", "hopper"),
        ("figure9", "No Embedding", "hopper"),
    }
    assert cells_of(filled, f"table10/TD3/{MAZE10}/seed0") == {("table10", "TD3", "maze2d")}
    # the release's critic input is an option no paper row sets; BC is in no paper table
    assert not cells_of(filled, "evidence/LWAIL-(difference-input)/hopper/seed0")
    assert not cells_of(filled, "plain/bc/hopper/seed0")
    assert not cells_of(filled, "maze/LWAIL/maze2d-medium/seed0")  # lwail on raw states


def test_options_tell_rows_apart_and_settings_name_them(tmp_path: Path) -> None:
    subsampled = dict(paper_grids()["table6"].row("LWAIL_subsample").options)
    write_run(tmp_path, None, "five", "lwail", "hopper", 0, 1.0, num_trajectories=5)
    write_run(tmp_path, None, "all", "lwail", "hopper", 0, 1.0, num_trajectories=None)
    write_run(tmp_path, None, "sub", "lwail", ANT, 0, 1.0, **subsampled)
    write_run(tmp_path, None, "wdail", "wdail", ANT, 1, 1.0, **subsampled)
    write_run(tmp_path, None, "part", "lwail", ANT, 2, 1.0, subsample=10)
    write_run(tmp_path, None, "contacts", "lwail", "ant", 3, 1.0, **subsampled)
    filled = filled_cells(tmp_path)
    assert cells_of(filled, "plain/five/hopper/seed0") == {("table4", "5 trajectories", "hopper")}
    assert cells_of(filled, "plain/all/hopper/seed0") == {
        ("table4", "All expert dataset", "hopper")
    }
    assert cells_of(filled, f"plain/sub/{ANT}/seed0") == {("table6", "LWAIL_subsample", "ant")}
    assert cells_of(filled, f"plain/wdail/{ANT}/seed1") == {("table6", "WDAIL_subsample", "ant")}
    assert not cells_of(filled, f"plain/part/{ANT}/seed2")  # every option of the row must agree
    assert not cells_of(filled, "plain/contacts/ant/seed3")  # Ant's 105 dims fill no cell
    # LWAIL on raw states is Table 5's No Embedding row; on a saved ICVF file, LWAIL's
    write_run(tmp_path, None, "raw", "lwail", "walker2d", 0, 1.0, encoder="none")
    write_run(tmp_path, None, "file", "lwail", "walker2d", 1, 1.0, encoder="phi/icvf.pt")
    filled = filled_cells(tmp_path)
    assert ("table5", "No Embedding", "walker2d") in cells_of(filled, "plain/raw/walker2d/seed0")
    assert ("table5", "LWAIL", "walker2d") in cells_of(filled, "plain/file/walker2d/seed1")
    settings = with_settings(final_scores(load_results(tmp_path))).set_index("run")["setting"]
    assert settings["plain/five/hopper/seed0"] == "lwail (num_trajectories=5)"
    assert settings[f"plain/part/{ANT}/seed2"] == "lwail (subsample=10)"


def test_a_cell_takes_one_run_per_seed_and_a_copy_yields(tmp_path: Path) -> None:
    original = write_run(tmp_path, "table4", "1 trajectory", "lwail", "hopper", 0, 100.0)
    copy = {"reused_from": original.relative_to(tmp_path).as_posix()}
    write_run(tmp_path, "table5", "LWAIL", "lwail", "hopper", 0, 100.0, record=copy)
    write_run(tmp_path, "table5", "LWAIL", "lwail", "hopper", 1, 50.0, scale="paper")
    filled = filled_cells(tmp_path)
    table5 = filled[filled["suite"] == "table5"]
    assert len(table5) == 2 and set(table5["scale"]) == {"quick", "paper"}  # one per budget
    assert table5[table5["scale"] == "quick"]["run"].tolist() == [
        original.relative_to(tmp_path).as_posix()
    ]
    # the provenance table says which cells a run matched but another run of its seed fills
    scores = with_settings(final_scores(load_results(tmp_path)))
    matches = cell_matches(scores)
    grid = runs_grid(scores, matches, one_per_seed(matches))
    fills = {row[0][0]: row[-1][0] for row in grid.rows}
    assert fills["table5/LWAIL/hopper/seed0"] == "passed over: T4 T5 T6 T7 T8 F8 F9"
    assert fills["table4/1-trajectory/hopper/seed0"] == "T4 T5 T6 T7 T8 F8 F9"


# Small-sample rules


def cell(values: tuple[float, ...], paper: float = 110.52) -> Cell:
    seeds = tuple(range(len(values)))
    mean = float(np.mean(values)) if values else math.nan
    std = float(np.std(values, ddof=1)) if len(values) > 1 else math.nan
    return Cell("LWAIL", "hopper", seeds, values, mean, std, paper, 1.06)


def test_a_cell_shows_seeds_below_3_and_the_difference_only_at_the_papers_budget() -> None:
    assert cell_lines(cell(()), QUICK, True) == ["—", "paper 110.52 ± 1.06 · 1M"]
    assert cell_lines(cell((106.4,)), QUICK, True) == [
        "106.40",
        "seed 0 · 200k",
        "paper 110.52 ± 1.06 · 1M",
    ]  # no difference at 200k: not comparable
    assert cell_lines(cell((100.0, 104.0)), QUICK, False) == [
        "102.00 (mean)",
        "s0 100.00, s1 104.00 · 200k",
    ]
    three = cell_lines(cell(LWAIL_HOPPER), PAPER, True)
    assert three == ["110.00 ± 10.00", "3 seeds · 1M", "paper 110.52 ± 1.06 · 1M", "Δ -0.52"]


def test_the_iqm_is_a_mean_at_3_runs_and_has_an_interval_only_from_3_seeds_a_task() -> None:
    one_each = aggregate([np.array([1.0]), np.array([5.0])])
    assert one_each.name == "mean" and not one_each.has_interval
    assert one_each.value == pytest.approx(3.0)
    three = aggregate([np.array([1.0, 2.0, 30.0])])
    assert three.name == "mean" and three.has_interval and three.value == pytest.approx(11.0)
    four = aggregate([np.array([1.0, 2.0, 3.0, 30.0])])
    assert four.name == "IQM" and four.value == pytest.approx(2.5)  # the 25% trim drops 1 a side
    mixed = aggregate([np.array([1.0, 2.0, 3.0]), np.array([4.0])])
    assert not mixed.has_interval  # one task below 3 seeds: no interval at all
    # each task weighs the same: the first task's extra seeds do not count
    assert (mixed.value, mixed.runs) == (pytest.approx(2.5), 2)


def test_iqm_interval_contains_the_iqm() -> None:
    rng = np.random.default_rng(1)
    groups = [rng.normal(50, 10, 5), rng.normal(80, 5, 3), np.array([20.0])]
    iqm, low, high = iqm_interval(groups)
    assert low <= iqm <= high
    assert low < high
    pooled = np.sort(np.concatenate(groups))
    assert iqm == pytest.approx(pooled[2:-2].mean())  # 9 scores: trim int(0.25 * 9) = 2 a side


def test_table_cells_and_iqm_rows(results: Path) -> None:
    filled = filled_cells(results)
    spec = paper_spec(paper_tables()["table5"])
    runs = filled[filled["suite"] == "table5"]
    cells = {(c.row, c.column): c for c in table_cells(runs, spec)}
    hopper = cells["LWAIL", "hopper"]
    assert hopper.n == 3 and hopper.mean == pytest.approx(110.0) and hopper.std == pytest.approx(10)
    assert hopper.paper_mean == pytest.approx(110.52)
    assert cells["LWAIL", "walker2d"].n == 0 and math.isnan(cells["LWAIL", AVERAGE].mean)
    grid = {row[0][0]: row for row in iqm_grid(runs, spec).rows}
    # LWAIL: hopper has 3 seeds, halfcheetah 1: below 3 seeds on a task no aggregate is given
    # (a mean over seed 0 of each task would rank rows by one run a task)
    assert grid["LWAIL"][1:] == [["n/a: 1 seed a task"], ["n/a"], ["2"], ["4"]]
    assert grid["No Embedding"][1:] == [["n/a: 1 seed a task"], ["n/a"], ["1"], ["1"]]
    assert not has_iqm(runs, spec)
    three = runs[runs["column"] == "hopper"]  # LWAIL's 3 hopper seeds alone: a mean of 3
    lwail = {row[0][0]: row for row in iqm_grid(three, spec).rows}["LWAIL"]
    assert lwail[1] == ["110.00 (mean)"] and lwail[2][0].startswith("[")
    assert lwail[3:] == [["1"], ["3"]] and has_iqm(three, spec)


# Verdicts


# The report: Markdown, PDF, CSVs


def test_markdown_cells_hold_ours_beside_the_papers(report: Path) -> None:
    text = (report / "REPORT.md").read_text()
    table5 = "Table 5: embedding methods: ours at quick scale, 200k env steps"
    assert table_cell(text, table5, "LWAIL", "hopper") == [
        "110.00 ± 10.00",
        "3 seeds · 200k",
        "paper 110.52 ± 1.06 · 1M",
    ]
    assert table_cell(text, table5, "LWAIL", "halfcheetah")[:2] == ["80.00", "seed 0 · 200k"]
    assert table_cell(text, table5, "No Embedding", "hopper")[0] == "50.00"
    assert table_cell(text, table5, "LWAIL", "walker2d") == ["—", "paper 105.30 ± 2.33 · 1M"]
    table4 = "Table 4: multiple expert trajectories: ours at quick scale"
    assert table_cell(text, table4, "1 trajectory", "hopper")[0] == "110.00 ± 10.00"
    table10 = "Table 10: TD3 with and without a sigmoid on the true reward: ours at quick"
    average = table_cell(text, table10, "TD3", "average")
    assert average == [
        f"{np.mean(list(TD3.values())):.2f}",
        "over tasks · 200k",
        "paper 96.14 · 1M",
    ]
    assert table_cell(text, table10, "TD3", "maze2d")[:2] == ["100.00", "seed 0 · 200k"]
    assert "table5/CURL/hopper/seed0 | complete | curve.csv" in text


def test_pdf_has_the_verdicts_first_the_numbers_and_numbered_pages(report: Path) -> None:
    from pypdf import PdfReader

    reader = PdfReader(report / "REPORT.pdf")
    pages = [page.extract_text() for page in reader.pages]
    first = re.sub(r"\s+", " ", pages[0])
    assert "LWAIL reproduction report" in first and "The paper's claims" in first
    for claim in ("Table 5: ICVF beats PW-DICE, CURL", "Table 10: a sigmoid", "Figure 9"):
        assert claim in first
    assert "too few seeds to decide" in first and "How these runs depart" in first
    assert "Headline: ours beside the paper's" in first and "commit " in first
    assert "Contents" in pages[1] and "Verdicts, comparison by comparison" in pages[1]
    assert "A comparison uses the tasks" in re.sub(r"\s+", " ", pages[1])
    for number, page in enumerate(pages, start=1):
        assert page.rstrip().endswith(f"{number} / {len(pages)}")
    every = re.sub(r"\s+", " ", "\n".join(pages))
    for shown in ("110.00 ± 10.00", "paper 110.52 ± 1.06", "90.00", "paper 105.54", "paper 120.14"):
        assert shown in every
    assert "Figure 8, quick scale" in every and "Figure 9, quick scale" in every
    assert len(pages) >= 8


def test_figures_and_heatmap_are_drawn(report: Path) -> None:
    names = {f.stem for f in (report / "figures").glob("*.png")}
    assert {"table5-quick-200k-curves", "table10-quick-200k-curves"} <= names
    assert {"figure8-quick-200k", "figure9-quick-200k", "no-suite-quick-curves"} <= names
    assert {"headline", "aggregate-profiles", "aggregate-sample-efficiency"} <= names
    assert "evidence-quick-curves" in names  # a suite's own grid, named as `lwail demo`'s is
    assert any(name.startswith("heatmap-maze") for name in names)
    pdfs = {f.stem for f in (report / "figures").glob("*.pdf")}
    assert names == pdfs
    text = (report / "REPORT.md").read_text()
    assert "Pseudo-reward of `maze/LWAIL/maze2d-medium/seed0`'s final critic" in text
    assert "The expert path is not drawn" in text  # its dataset is not on this machine


def test_tables_2_and_3_are_set_beside_ours(results: Path, report: Path, tmp_path: Path) -> None:
    from lwail.report.appendix import hyperparameters, measured_random_data, paper_random_data

    assert paper_random_data().loc["ant", "size"] == 999_930  # the appendix's Table 2
    stats = tmp_path / "random-data-stats.md"  # as bench/random_data_stats.py writes it
    stats.write_text(
        "| task | ours: transitions, episodes | ours: normalized return | paper's dataset |\n"
        "| --- | --- | --- | --- |\n| hopper | 1000000, 44975 | 1.16 +- 0.53 | Hopper-random-v2 |\n"
    )
    assert measured_random_data(stats) == {"hopper": ("1000000, 44975", "1.16 ± 0.53")}
    assert measured_random_data(tmp_path / "absent.md") == {}
    scores = with_settings(final_scores(load_results(results)))
    lwail = int((scores["method"] == "lwail").sum())
    lines = {(h.type, h.name): h for h in hyperparameters(scores)}
    length = lines["Actor", "Training length"]
    assert length.ours == f"200k steps ({lwail} runs)" and length.same is False
    # a key older runs do not record is the typed config's default, the paper's here
    assert lines["Disc.", "Learning Rate"].ours == f"0.001 ({lwail} runs)"
    assert lines["Disc.", "Learning Rate"].same and lines["Disc.", "Optimizer"].same is None
    # the maze run's small critic: the runs disagree, and so not all are the paper's
    network = lines["Disc.", "Network Size"]
    assert network.ours == f"[64, 64] ({lwail - 1} runs), [8, 8] (1 run)" and not network.same
    text = (report / "REPORT.md").read_text()
    assert "## Tables 2 and 3: random data and hyperparameters" in text
    assert "| Disc. | Network Size | [64, 64] | [64, 64] (" in text
    departs = (  # the env steps have a line of their own
        "- Hyperparameters (Table 3) of the LWAIL runs: `critic.hidden` (network size) "
        f"[64, 64] ({lwail - 1} runs), [8, 8] (1 run), not [64, 64].\n"
    )
    assert departs in text


def test_a_run_passed_over_in_a_grid_is_not_listed_as_taken_by_none(tmp_path: Path) -> None:
    """Two folders of the same seed and setting: the grid takes the first, and the second is
    named as passed over, not among the runs no grid takes."""
    from lwail.report.sections import own_grids, passed_over

    write_run(tmp_path, "evidence", "GAIL", "gail", "hopper", 0, 30.0)
    write_run(tmp_path, None, "gail", "gail", "hopper", 0, 30.0)
    scores = with_settings(final_scores(load_results(tmp_path)))
    assert [name for name, _, _ in own_grids(scores)] == ["evidence"]
    assert passed_over(scores) == [
        "`plain/gail/hopper/seed0` (`evidence/GAIL/hopper/seed0` fills its cell of evidence)"
    ]


def test_the_scores_come_out_as_csv(report: Path, results: Path) -> None:
    scores = pd.read_csv(report / "scores.csv")
    counted = final_scores(load_results(results))
    assert len(scores) == 5 * len(counted) and scores["run"].nunique() == len(counted)
    finals = pd.read_csv(report / "final_scores.csv").set_index("run")
    assert finals.loc["table5/LWAIL/hopper/seed1", "final"] == pytest.approx(110.0)
    assert finals.loc["plain/bc/hopper/seed0", "setting"] == "bc"
    cells = pd.read_csv(report / "cells.csv")
    hopper = cells[(cells["table"] == "table5") & (cells["row"] == "LWAIL")]
    hopper = hopper[hopper["column"] == "hopper"].iloc[0]
    assert hopper["n"] == 3 and hopper["paper_mean"] == pytest.approx(110.52)
    assert not hopper["comparable"]


def test_the_same_runs_give_the_same_report_byte_for_byte(
    results: Path, report: Path, tmp_path: Path
) -> None:
    """A committed report is regenerated, not redrawn: every file comes out the same (no date
    in the PDFs, the figures' included)."""
    build_report(results, tmp_path)
    made = sorted(p.relative_to(report) for p in report.rglob("*") if p.is_file())
    again = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert made == again
    for name in made:
        assert (report / name).read_bytes() == (tmp_path / name).read_bytes(), name


def test_a_tree_where_nothing_counts_still_gives_a_report(tmp_path: Path) -> None:
    write_run(
        tmp_path / "runs", "table5", "CURL", "lwail-curl", "ant", 0, 1.0, {"status": "failed"}
    )
    built = build_report(tmp_path / "runs", tmp_path / "out")
    assert built.counted == 0 and built.skipped == 1 and built.pdf.is_file()
    assert "no run fills its cells" in (tmp_path / "out" / "REPORT.md").read_text()


def test_typeset_text_is_never_read_as_markup(tmp_path: Path) -> None:
    import typst
    from pypdf import PdfReader

    from lwail.report.document import Document, Section, Text
    from lwail.report.typeset import source

    odd = 'a "quote", a \\ backslash, #hash $dollar$ *star* _under_ [bracket] <tag> @at'
    document = Document("t", [Text(f"{odd} and `code #x`")], [Section("s #1", [Text(odd)])])
    path = tmp_path / "t.pdf"
    path.write_bytes(typst.compile(source(document).encode(), ignore_system_fonts=True))
    text = " ".join(p.extract_text() for p in PdfReader(path).pages)
    assert "#hash $dollar$ *star* _under_ [bracket] <tag> @at" in re.sub(r"\s+", " ", text)


def test_heatmap_of_a_toy_reward_masks_the_walls() -> None:
    from lwail.envs.maze2d import HEATMAP_PER_CELL, layout, maze_grid
    from lwail.report.figures import reward_heatmap

    maze = layout("Medium")
    goal = maze.cell_to_xy(maze.goal)
    points, walls, extent = maze_grid(maze, per_cell=4)
    grid = np.asarray(maze.grid)
    assert walls.sum() == (grid == 1).sum() * 16 and len(points) == grid.size * 16
    assert extent == (-4.0, 4.0, -4.0, 4.0)
    cells = [maze.xy_to_cell(p) for p in points[~walls]]
    assert all(maze.free(c) for c in cells)

    def toy(xy: np.ndarray) -> np.ndarray:
        return -np.linalg.norm(xy - goal, axis=1)

    path = np.array([maze.cell_to_xy(maze.start), goal])
    shown, _, _ = maze_grid(maze, HEATMAP_PER_CELL)
    figure = reward_heatmap(toy(shown), maze, HEATMAP_PER_CELL, "toy", [path])
    image = figure.axes[0].images[0].get_array()
    assert np.isnan(np.asarray(image.filled(np.nan))).sum() == (grid == 1).sum() * 144
    assert any(line.get_label() == "expert path" for line in figure.axes[0].get_lines())


def maze_reward(expert: np.ndarray) -> Any:
    """A maze2d LWAIL reward on raw states with a small fresh critic, on the Medium maze."""
    import torch

    from lwail.envs.maze2d import layout
    from lwail.rl.critic import CriticConfig
    from lwail.rl.embedding import Identity
    from lwail.rl.rewards import WassersteinReward

    torch.manual_seed(0)
    return WassersteinReward(
        encoder=Identity(4),
        config=CriticConfig(hidden=(8, 8)),
        expert_obs=expert[:-1],
        expert_next_obs=expert[1:],
        learning_starts=10,
        device="cpu",
        generator=torch.Generator().manual_seed(0),
        maze=layout("Medium"),
    )


def maze_sections(root: Path) -> list[Any]:
    from lwail.report.sections import heatmap_section

    scores = with_settings(final_scores(load_results(root)))
    return heatmap_section(scores, root).blocks


LOCAL_ENCODER = "/elsewhere/.cache/encoders/maze2d-medium/icvf-20000steps.pt"
"""An encoder file in some machine's cache: not in the repository."""


def test_a_maze_run_saves_its_heat_map_and_the_report_draws_it_from_that_alone(
    tmp_path: Path,
) -> None:
    """The map is drawn from the run's heatmap.npz, though its encoder is nowhere here."""
    from lwail.envs.maze2d import HEATMAP_PER_CELL, layout, maze_grid
    from lwail.report.document import Plot
    from lwail.rl.rewards import HEATMAP_FILE

    maze = layout("Medium")
    line = np.linspace(maze.cell_to_xy(maze.start), maze.cell_to_xy((1, 2)), 21)
    expert = np.hstack([line, np.tile([0.5, 0.0], (21, 1))])  # 20 pairs, 0.05 m apart
    reward = maze_reward(expert)
    folder = write_run(
        tmp_path, "maze", "LWAIL", "lwail", "maze2d-medium", 0, 90.0, encoder_path=LOCAL_ENCODER
    )
    reward.save(folder)
    points, walls, _ = maze_grid(maze, HEATMAP_PER_CELL)
    with np.load(folder / HEATMAP_FILE) as saved:
        assert np.array_equal(saved["points"], points) and str(saved["maze"]) == "Medium"
        assert np.allclose(saved["reward"], reward.at_rest_rewards(points))
        assert int(saved["expert_pairs"]) == 20 and saved["expert_obs"].shape == (20, 4)
    (plot,) = [block for block in maze_sections(tmp_path) if isinstance(block, Plot)]
    assert "from its heatmap.npz, written by the run" in plot.caption
    assert "the 20 expert pairs the critic was trained against" in plot.caption
    assert "0.050 m apart on average" in plot.caption and "at 0.50 m/s" in plot.caption
    image = np.asarray(plot.figure.axes[0].images[0].get_array().filled(np.nan)).ravel()
    assert np.isnan(image).sum() == walls.sum()
    assert np.allclose(image[~walls], reward.at_rest_rewards(points)[~walls])
    (path,) = [
        line for line in plot.figure.axes[0].get_lines() if line.get_label() == "expert path"
    ]
    assert len(path.get_xdata()) == 21  # the pairs chained back into one trajectory


def test_a_maze_run_that_cannot_be_drawn_says_it_needs_a_rerun_in_one_line(
    tmp_path: Path,
) -> None:
    """A run older than heatmap.npz, whose critic needs an encoder the repository lacks: one
    line, no path, no error text."""
    import torch

    from lwail.rl.critic import Critic

    critic = {"hidden": [8, 8], "input_form": "concat"}
    folder = write_run(
        tmp_path,
        "maze",
        "LWAIL",
        "lwail",
        "maze2d-medium",
        0,
        90.0,
        critic=critic,
        encoder="auto",
        encoder_path=LOCAL_ENCODER,
    )
    torch.save(Critic(4, hidden=(8, 8)).state_dict(), folder / "critic.pt")
    (line,) = maze_sections(tmp_path)
    assert line.body == (
        "`maze/LWAIL/maze2d-medium/seed0`: not drawn; the map needs a rerun of this run: it "
        "predates the heatmap.npz that maze2d LWAIL runs write at their end, and its critic.pt "
        "cannot be scored here: the ICVF encoder it used is not in the repository."
    )


def test_the_expert_path_is_the_trajectory_the_run_imitated() -> None:
    from lwail.data.store import make_episode, save_dataset
    from lwail.report.heatmap import ExpertPath, expert_path
    from lwail.tasks import get_task

    task = get_task("maze2d-medium")
    steps = 20
    xy = np.stack([np.linspace(-2.5, 2.5, steps + 1), np.zeros(steps + 1)], axis=1)
    velocity = np.tile([5.0 / steps / 0.1, 0.0], (steps + 1, 1))  # the speed the steps imply
    episode = make_episode(
        np.hstack([xy, velocity]),
        np.zeros((steps, 2)),
        np.ones(steps),
        np.zeros(steps, dtype=bool),
        np.eye(1, steps, steps - 1, dtype=bool)[0],
    )
    dataset = "test/maze2d-medium/expert-v0"
    save_dataset(dataset, [episode], task, {}, algorithm_name="line", description="a line")
    config = {"task": task.name, "expert_dataset_id": dataset, "num_trajectories": 1}
    path = expert_path(config)
    assert isinstance(path, ExpertPath) and len(path.paths) == 1
    assert path.paths[0].shape == (steps + 1, 2)
    assert path.step == pytest.approx(0.25) and path.speed == pytest.approx(2.5)
    absent = expert_path({**config, "expert_dataset_id": "test/maze2d-medium/none-v0"})
    assert absent == "its expert dataset test/maze2d-medium/none-v0 is not on this machine"


def test_cli_report_and_bad_input(
    results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lwail.cli import main

    assert main(["report", "--results", str(results), "--out", str(tmp_path), "--suite", "x"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("lwail: error: unknown suite 'x'; valid: table4") and "\n" not in error
    assert main(["report", "--results", str(tmp_path / "none"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "REPORT.md").exists()
    args = ["report", "--results", str(results), "--out", str(tmp_path), "--suite", "table10"]
    assert main(args) == 0
    text = (tmp_path / "REPORT.md").read_text()
    assert "Table 10" in text and "Table 5" not in text
    assert (tmp_path / "REPORT.pdf").is_file() and (tmp_path / "final_scores.csv").is_file()


def test_paper_tables_match_the_appendix_shape() -> None:
    tables = paper_tables()
    assert list(tables) == [f"table{n}" for n in range(4, 11)]
    assert tables["table9"].columns == ("halfcheetah",) and not tables["table9"].has_average
    assert tables["table10"].columns == ("hopper", "halfcheetah", "walker2d", "ant", "maze2d")
    assert tables["table7"].rows == ("LWAIL+TD3 (original)", "LWAIL+PPO")
    for table in tables.values():
        if not table.has_average:
            continue
        values = table.values.pivot(index="row", columns="column", values="paper_mean")
        means = values[list(table.columns)].mean(axis=1)
        assert np.allclose(means, values[AVERAGE], atol=0.011), table.name


COMMITTED = Path(__file__).resolve().parent.parent / "results" / "quick" / "report"
ABSOLUTE_PATH = re.compile(r"(?<![\w.])/(?:work|home|root|tmp|Users|mnt|opt|var|srv|private)/")


def committed_texts() -> dict[str, str]:
    """The text of every file of the committed report: REPORT.md and the CSVs as they are,
    REPORT.pdf and each figure's PDF as pypdf extracts them (a figure's PNG is the same drawing
    as its PDF, whose text is searchable: `lwail.report.build.RC`)."""
    from pypdf import PdfReader

    texts = {}
    for path in sorted(COMMITTED.rglob("*")):
        name = path.relative_to(COMMITTED).as_posix()
        if path.suffix in (".md", ".csv"):
            texts[name] = path.read_text()
        elif path.suffix == ".pdf":
            texts[name] = " ".join(page.extract_text() for page in PdfReader(path).pages)
    return texts


def test_the_committed_report_holds_no_local_path_and_no_error_text() -> None:
    """What `lwail report --results results/quick` committed, every file of it: no machine's
    absolute path (a clone's report would differ) and no exception printed in place of a
    figure."""
    texts = committed_texts()
    assert {"REPORT.md", "REPORT.pdf", "scores.csv", "final_scores.csv", "cells.csv"} <= set(texts)
    assert any(name.startswith("figures/") for name in texts)
    for name, text in texts.items():
        found = ABSOLUTE_PATH.search(text)
        assert not found, (name, found)
        for error in ("Error:", "Exception", "Traceback"):
            assert error not in text, (name, error)


def test_the_absolute_path_scan_finds_one() -> None:
    """The scan above, on a line that holds the path the issue found: it must fire."""
    found = "not drawn: encoder file /work/main/.cache/encoders/x.pt does not exist"
    assert ABSOLUTE_PATH.search(found) and not ABSOLUTE_PATH.search("results/quick/work/x")
