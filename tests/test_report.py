"""The report: a small results tree of fake runs with known numbers -> frame, tables, PDF.

The tree holds complete runs (Table 5's LWAIL on hopper over 3 seeds, Table 10's TD3 on all five
columns, LWAIL with and without ICVF for Figures 8-9, a maze2d run with a saved critic), and
runs that must be skipped: one still running, one failed, one without status.json, one with a
corrupt curve.csv, one with a corrupt config.json.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lwail.io import write_json, write_text
from lwail.report.build import build_report
from lwail.report.frame import COLUMNS, final_scores, load_results, skipped
from lwail.report.paper import AVERAGE, paper_tables
from lwail.report.tables import cells, iqm_interval, spec_for

STEPS = (0, 10_000, 20_000)
LWAIL_HOPPER = (100.0, 110.0, 120.0)
"""Final scores of Table 5's LWAIL on hopper, seeds 0-2: mean 110, sample std 10."""
TD3 = {"hopper": 90.0, "halfcheetah": 70.0, "walker2d": 80.0, "ant": 60.0, "maze2d-medium": 100.0}


def curve_csv(final: float, pseudo: bool = False) -> str:
    """Three evaluations rising linearly to `final`; true and pseudo rewards rising with it."""
    rows = []
    for i, step in enumerate(STEPS):
        score = final * i / (len(STEPS) - 1)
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
    suite: str,
    row: str,
    method: str,
    task: str,
    seed: int,
    final: float,
    status: dict[str, Any] | None = None,
    **config: Any,
) -> Path:
    folder = root / suite / row.replace(" ", "-") / task / f"seed{seed}"
    labels = {"suite": suite, "row": row, "scale": "quick"}
    full = {"task": task, "seed": seed, "scale": "quick", "num_trajectories": 1, "subsample": 1}
    write_json(
        folder / "config.json",
        {"method": method, "labels": labels, "config": full | config, "machine": {}, "commit": "x"},
    )
    write_text(folder / "curve.csv", curve_csv(final, pseudo=method.startswith("lwail")))
    write_json(folder / "status.json", status or {"status": "complete", "wall_time_s": 3.0})
    return folder


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tree(tmp_path_factory.mktemp("results"))


def build_tree(root: Path) -> Path:
    """The fake results tree described at the top."""
    for seed, final in enumerate(LWAIL_HOPPER):
        write_run(root, "table5", "LWAIL", "lwail", "hopper", seed, final, encoder="auto")
    write_run(root, "table5", "LWAIL", "lwail", "halfcheetah", 0, 80.0, encoder="auto")
    for task, final in TD3.items():
        write_run(root, "table10", "TD3", "td3", task, 0, final)
    write_run(root, "figure9", "No Embedding", "lwail-noemb", "hopper", 0, 50.0, encoder="none")
    mismatch = {"encoder": "auto", "expert_dataset": "lwail/halfcheetah-mismatch/expert-v0"}
    write_run(root, "table9", "LWAIL", "lwail", "halfcheetah", 0, 24.0, **mismatch)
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
    """A maze2d LWAIL run on raw states that saved its critic (the critic.pt contract)."""
    import torch

    from lwail.critic import Critic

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


def table_cell(markdown: str, title: str, row: str, column: str) -> str:
    """The cell (row, column) of the first Markdown table after the bold `title` line."""
    block = markdown.split(f"**{title}")[1].split("\n\n")[1]
    lines = [line.strip("|").split(" | ") for line in block.strip().splitlines()]
    header = [h.strip() for h in lines[0]]
    body = {cells[0].strip(): cells for cells in lines[2:]}
    return body[row][header.index(column)].strip()


def test_frame_is_tidy_and_complete_runs_count(results: Path) -> None:
    frame = load_results(results)
    assert list(frame.columns) == list(COLUMNS)
    scores = final_scores(frame)
    assert len(scores) == 3 + 1 + len(TD3) + 1 + 1 + 1
    lwail = scores[(scores["suite"] == "table5") & (scores["column"] == "hopper")]
    assert sorted(lwail["final"]) == list(LWAIL_HOPPER)
    assert set(lwail["final_step"]) == {STEPS[-1]}
    assert scores.set_index("task").loc["maze2d-medium", "column"].tolist() == ["maze2d"] * 2


def test_skipped_runs_are_named_with_their_reason(results: Path) -> None:
    runs = skipped(load_results(results)).set_index("run")["reason"]
    assert len(runs) == 5
    assert runs["table5/PW-DICE/hopper/seed0"] == "status running"
    assert runs["table5/CURL/ant/seed0"] == "failed: diverged: critic/loss became nan"
    assert runs["table5/CURL/hopper/seed0"].startswith("curve.csv")
    assert "no status.json" in runs["table5/CURL/walker2d/seed0"]
    assert runs["table5/CURL/halfcheetah/seed0"].startswith("config.json unreadable")


def test_cells_mean_sample_std_paper_and_difference(results: Path) -> None:
    scores = final_scores(load_results(results))
    table5 = scores[scores["suite"] == "table5"]
    spec = spec_for("table5", table5, paper_tables()["table5"])
    table = cells(table5, spec).set_index(["row", "column"])
    hopper = table.loc[("LWAIL", "hopper")]
    assert hopper["n"] == 3
    assert hopper["mean"] == pytest.approx(110.0)
    assert hopper["std"] == pytest.approx(10.0)  # sample std; the population std is 8.16
    assert hopper["paper_mean"] == pytest.approx(110.52)
    assert hopper["diff"] == pytest.approx(110.0 - 110.52)
    assert table.loc[("LWAIL", "walker2d"), "n"] == 0
    assert math.isnan(table.loc[("LWAIL", "walker2d"), "mean"])
    assert math.isnan(table.loc[("LWAIL", AVERAGE), "mean"])


def test_markdown_cells_show_ours_paper_difference_and_dashes(report: Path) -> None:
    text = (report / "REPORT.md").read_text()
    title = "Table 5: embedding methods (ours at scale quick)"
    hopper = table_cell(text, title, "LWAIL", "hopper").split("<br>")
    assert hopper == ["110.00 ± 10.00", "n=3, quick", "paper 110.52 ± 1.06", "Δ -0.52"]
    assert table_cell(text, title, "LWAIL", "halfcheetah").startswith("80.00<br>n=1, quick")
    walker = table_cell(text, title, "LWAIL", "walker2d").split("<br>")
    assert walker == ["—", "paper 105.30 ± 2.33", "Δ —"]
    assert table_cell(text, title, "LWAIL", "average").startswith("—")
    assert table_cell(text, title, "PW-DICE", "hopper").startswith("—")
    td3 = "Table 10: TD3 with and without a sigmoid on the true reward (ours at scale quick)"
    average = table_cell(text, td3, "TD3", "average").split("<br>")
    expected = np.mean(list(TD3.values()))
    assert average == [f"{expected:.2f}", "paper 96.14", f"Δ {expected - 96.14:+.2f}"]
    assert "table5/CURL/hopper/seed0 | complete | curve.csv" in text


def test_iqm_interval_contains_the_iqm() -> None:
    rng = np.random.default_rng(1)
    groups = [rng.normal(50, 10, 5), rng.normal(80, 5, 3), np.array([20.0])]
    iqm, low, high = iqm_interval(groups)
    assert low <= iqm <= high
    assert low < high
    pooled = np.sort(np.concatenate(groups))
    assert iqm == pytest.approx(pooled[2:-2].mean())  # 9 scores: trim int(0.25 * 9) = 2 a side


def test_report_iqm_rows(report: Path) -> None:
    text = (report / "REPORT.md").read_text()
    cell = table_cell(text, "IQM over tasks, scale quick", "LWAIL", "IQM [95% CI]")
    iqm, low, high = map(float, re.findall(r"-?\d+\.\d+", cell))
    assert low <= iqm <= high


def test_pdf_holds_the_tables_and_figures(report: Path) -> None:
    from pypdf import PdfReader

    reader = PdfReader(report / "REPORT.pdf")
    pages = [page.extract_text() for page in reader.pages]
    every = "\n".join(pages)
    assert "No Embedding" in every and "110.00 ± 10.00" in every and "paper 110.52" in every
    figures = sorted((report / "figures").glob("*.png"))
    names = {f.stem for f in figures}
    assert {"table5-quick-curves", "table10-quick-curves", "figure8-quick", "figure9-quick"} <= (
        names
    )
    assert any(name.startswith("heatmap-maze") for name in names)
    assert {f.with_suffix(".pdf").name for f in figures} <= {
        f.name for f in (report / "figures").glob("*.pdf")
    }
    tables = len(paper_tables()) + 2  # the paper's, plus the runs' own suites figure9 and maze
    assert len(reader.pages) >= tables + len(figures)


def test_heatmap_of_a_toy_reward_masks_the_walls() -> None:
    from lwail.maze2d import layout
    from lwail.report.figures import maze_grid, reward_heatmap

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

    figure = reward_heatmap(toy, maze, "toy")
    image = figure.axes[0].images[0].get_array()
    assert np.isnan(np.asarray(image.filled(np.nan))).sum() == (grid == 1).sum() * 144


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


def test_figures_8_and_9_select_standard_lwail_and_no_embedding(results: Path) -> None:
    from lwail.report.build import standard_lwail, without_icvf
    from lwail.report.frame import counted

    runs = counted(load_results(results))
    standard = set(standard_lwail(runs)["run"])
    assert standard == {f"table5/LWAIL/hopper/seed{s}" for s in range(3)} | {
        "table5/LWAIL/halfcheetah/seed0"
    }  # not Table 9's mismatched expert, nor the maze run on raw states
    assert set(without_icvf(runs)["run"]) == {"figure9/No-Embedding/hopper/seed0"}
