"""`lwail report --fill`: the tables of Markdown documents, generated from run folders.

The committed documents must be what their runs give (a number typed by hand, or a run changed
since, fails here); a small tree of fake runs checks each table kind's numbers and marks.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from lwail.errors import UserError
from lwail.io import write_json, write_text
from lwail.report.fill import END, UNTRAINED, fill, filled

REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = sorted(
    path.relative_to(REPO).as_posix()
    for folder in ("results", "bench", "docs")
    for path in (REPO / folder).rglob("*.md")
    if "<!-- lwail table " in path.read_text()
)


def test_documents_with_generated_tables_are_found() -> None:
    assert "results/quick/README.md" in DOCUMENTS and "results/quick/RUNS.md" in DOCUMENTS


@pytest.mark.parametrize("document", DOCUMENTS)
def test_a_committed_documents_tables_are_what_its_runs_give(document: str) -> None:
    path = REPO / document
    text, count = filled(path)
    assert count >= 1
    assert text == path.read_text(), f"`lwail report --fill {document}` changes it"


def write_run(folder: Path, method: str, finals: list[float], record: dict, **config) -> None:
    """A complete run whose evaluations at steps 0, 100, ... score `finals`."""
    steps = [100 * i for i in range(len(finals))]
    full = {"seed": 0, "scale": "quick", "total_steps": steps[-1], **config}
    write_json(folder / "config.json", {"method": method, "config": full, **record})
    header = "step,normalized_score,pseudo_reward,wall_time_s"
    rows = [
        f"{step},{score},{0.5 + score / 100},{10.0 * (i + 1)}"
        for i, (step, score) in enumerate(zip(steps, finals, strict=True))
    ]
    write_text(folder / "curve.csv", "\n".join([header, *rows]) + "\n")
    write_json(folder / "status.json", {"status": "complete", "wall_time_s": 120.0})
    if method.startswith("lwail"):
        write_text(folder / "train.csv", "step,critic/wasserstein\n100,-1.9\n150,\n200,-0.5\n")


@pytest.fixture()
def tree(tmp_path: Path) -> Path:
    """A project (its pyproject.toml) with results/: LWAIL on a 20k-step ICVF through the
    evidence suite, TD3 made by `lwail train` on two seeds, LWAIL on a checked ICVF."""
    write_text(tmp_path / "pyproject.toml", "")
    results = tmp_path / "results"
    suite = {"labels": {"suite": "evidence", "row": "LWAIL", "scale": "quick"}, "commit": "abc"}
    short = {"encoder": "auto", "icvf_steps": 20_000, "expert_score": 99.0}
    lwail = results / "evidence/quick/lwail/hopper/seed0"
    write_run(lwail, "lwail", [0, 10, 20, 30], suite, task="hopper", **short)
    for seed, finals in ((0, [0, 40, 50, 60]), (1, [0, 70, 80, 90])):
        td3 = results / f"td3/hopper/seed{seed}"
        write_run(td3, "td3", finals, {"commit": "def"}, task="hopper", seed=seed)
    checked = {"encoder": "auto", "encoder_check": {"passes": True}, "icvf_steps": 20_000}
    walker = results / "lwail/walker2d/seed0"
    write_run(walker, "lwail", [0, 1, 2, 3], {}, task="walker2d", **checked)
    return tmp_path


def document(root: Path, *markers: str) -> Path:
    path = root / "results" / "README.md"
    body = "\n\n".join(f"<!-- lwail table {m} -->\nstale\n{END}" for m in markers)
    write_text(path, f"# runs\n\n{body}\n")
    return path


def table_rows(text: str, marker: str) -> dict[str, list[str]]:
    block = text.split(f"<!-- lwail table {marker} -->\n", 1)[1].split(END, 1)[0]
    lines = [line for line in block.splitlines() if line.startswith("|")]
    rows = [[cell.strip() for cell in line[1:-1].split("|")] for line in lines]
    return {cells[0]: cells[1:] for cells in rows}


def test_a_grid_gives_final_scores_marks_a_short_icvf_and_the_critic(tree: Path) -> None:
    path = document(tree, "grid rows=td3", "grid value=critic")
    assert fill(path) == 2
    text = path.read_text()
    final = table_rows(text, "grid rows=td3")
    assert list(final)[:4] == ["row", "---", "expert", "step 0"]
    assert list(final)[4] == "td3"  # rows= first, then the others sorted
    assert final["lwail"] == [f"20.0 {UNTRAINED}", "2.0"]  # the mean of the last 3
    assert final["td3"] == ["50.0", ""]  # seed 0 only
    assert final["expert"] == ["99.0", ""]
    assert f"{UNTRAINED}: on an ICVF encoder of 20k steps" in text
    assert table_rows(text, "grid value=critic")["lwail"] == ["-1.90 -> -0.50", "-1.90 -> -0.50"]
    assert "stale" not in text and fill(path) == 2 and path.read_text() == text


def test_seeds_curves_and_runs(tree: Path) -> None:
    runs = "runs runs=td3/hopper/seed1 columns=final,best,ratio,wall,pseudo"
    path = document(tree, "seeds", "curves row=td3", runs)
    fill(path)
    text = path.read_text()
    assert table_rows(text, "seeds")["td3"] == ["50.0", "80.0", "65.0 (2)"]
    assert table_rows(text, "curves row=td3")["300"] == ["60.0", "90.0", "75.0"]
    row = table_rows(text, runs)["results/td3/hopper/seed1"]
    assert row == ["80.0", "90.0 (300)", "0.89", "2 min", "1.300"]


def test_commands_are_rebuilt_from_each_runs_config(tree: Path) -> None:
    path = document(tree, "commands")
    fill(path)
    rows = table_rows(path.read_text(), "commands")
    suite = rows["results/evidence/quick/lwail/hopper/seed0"]
    assert suite[0] == (
        "`lwail suite run evidence --scale quick --rows lwail --tasks hopper --seeds 0 "
        "--out results`"
    )
    assert suite[1:4] == ["abc", "20k", "99.0"]
    plain = rows["results/td3/hopper/seed1"]
    assert plain[0] == (
        "`lwail train td3 --task hopper --seed 1 --scale quick --out results/td3/hopper/seed1`"
    )
    assert rows["results/lwail/walker2d/seed0"][2] == ""  # its ICVF passed the check


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("# no tables\n", "has no generated tables"),
        ("<!-- lwail table grid -->\n", "has no `<!-- end lwail table -->`"),
        (f"<!-- lwail table sums -->\n{END}\n", "unknown table kind"),
        (f"<!-- lwail table grid value=mean -->\n{END}\n", "unknown grid value"),
        (f"<!-- lwail table runs runs=td3/nowhere -->\n{END}\n", "no counted run at"),
    ],
)
def test_bad_documents_are_refused_and_left_as_they_were(
    tree: Path, text: str, message: str
) -> None:
    path = tree / "results" / "bad.md"
    write_text(path, text)
    with pytest.raises(UserError, match=re.escape(message)):
        fill(path)
    assert path.read_text() == text


def test_the_cli_fills_a_document(tree: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from lwail.cli import main

    path = document(tree, "seeds")
    assert main(["report", "--fill", str(path)]) == 0
    assert "1 generated table written" in capsys.readouterr().out
    assert json.loads((tree / "results/td3/hopper/seed1/config.json").read_text())["method"]
