"""The suite files: they hold the appendix's rows and columns, every key is checked, and the grid
they plan has one trial per row, task and seed in its own folder."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from lwail.errors import UserError
from lwail.experiments.registry import all_methods
from lwail.experiments.suites import load_suite, plan, slugify, suite_names
from lwail.report.frame import task_column

REPO = Path(__file__).resolve().parents[1]

MUJOCO = ("hopper", "halfcheetah", "walker2d", "ant-no-contacts")
# The appendix's tables and figures: columns (as tasks) and row names, as printed.
APPENDIX = {
    "table4": (MUJOCO, ["1 trajectory", "5 trajectories", "All expert dataset"]),
    "table5": (MUJOCO, ["LWAIL", "PW-DICE", "CURL", "No Embedding"]),
    "table6": (MUJOCO, ["LWAIL", "LWAIL_subsample", "WDAIL_subsample", "IQlearn_subsample"]),
    "table7": (MUJOCO, ["LWAIL+TD3 (original)", "LWAIL+PPO"]),
    "table8": (MUJOCO, ["LWAIL", "WDAIL+ICVF", "IQlearn+ICVF", "GAIL+ICVF"]),
    "table9": (("halfcheetah",), ["LWAIL", "SMODICE", "SAIL", "ORIL"]),
    "table10": ((*MUJOCO, "maze2d-medium-dense"), ["TD3", "TD3+Sigmoid reward"]),
    "figure8": (MUJOCO, ["LWAIL"]),
    "figure9": (MUJOCO, ["LWAIL", "No Embedding"]),
}


def test_there_is_one_suite_per_table_and_figure_of_the_appendix():
    # and `make demo`'s own, and the quick-scale evidence grid
    assert sorted(suite_names()) == sorted([*APPENDIX, "demo", "evidence"])


@pytest.mark.parametrize("name", sorted(APPENDIX))
def test_suites_hold_the_appendix_rows_and_columns(name):
    suite = load_suite(name)
    tasks, labels = APPENDIX[name]
    assert suite.tasks == tasks
    assert [row.label for row in suite.rows] == labels
    caption = name.replace("table", "Table ").replace("figure", "Figure ")
    assert suite.title.startswith(f"{caption}:")
    assert suite.seeds == (0, 1, 2, 3, 4) and suite.scale == "paper"
    paper = REPO / "lwail" / "report" / "paper" / f"{name}.csv"
    if paper.exists():  # the report's transcription of the table: the same rows and columns
        table = pd.read_csv(paper)
        assert table["row"].tolist() == labels
        columns = [
            c for c in table.columns if c not in ("row", "average", *table.filter(like="_std"))
        ]
        assert columns == [task_column(t) for t in tasks]
        assert ("average" in table.columns) == suite.average


def test_the_special_rows():
    table5 = load_suite("table5")
    assert [r.method for r in table5.rows] == ["lwail", "lwail-pwdice", "lwail-curl", "lwail-noemb"]
    table9 = load_suite("table9")
    assert [r.label for r in table9.runnable] == ["LWAIL"]
    assert table9.row("LWAIL").options == {"expert_dataset": "lwail/halfcheetah-mismatch/expert-v0"}
    assert all(r.method is None for r in table9.rows if r.paper_only)
    table10 = load_suite("table10")
    assert table10.columns[-1] == "Maze2D" and "maze2d-medium-dense" in table10.note
    assert load_suite("table4").row("All expert dataset").options == {"num_trajectories": "all"}
    table6 = {"num_trajectories": 10, "trajectory_pool": 50, "subsample": 10}
    assert load_suite("table6").row("WDAIL_subsample").options == table6
    assert load_suite("figure8").curves == (
        "true_reward_per_step",
        "pseudo_reward",
        "pseudo_reward_raw",
    )
    assert [r.method for r in load_suite("figure9").rows] == ["lwail", "lwail-noemb"]


@pytest.mark.parametrize("name", sorted(APPENDIX))
def test_every_implemented_row_plans_a_valid_config(name, tmp_path):
    """Each row's options are fields of its method's config; rows of methods still to come are
    checked the day they land (plan refuses them until then)."""
    suite = load_suite(name)
    registered = sorted({r.method for r in suite.runnable if r.method in all_methods()})
    if not registered:
        pytest.skip(f"no method of {name} is implemented yet")
    trials = plan(suite, scale="smoke", methods=registered, storage=tmp_path)
    rows = [r for r in suite.runnable if r.method in registered]
    assert len(trials) == len(rows) * len(suite.tasks) * 5
    assert len({t.out for t in trials}) == len(trials)
    assert {t.id for t in trials} == {str(t.out.relative_to(tmp_path)) for t in trials}


def test_the_grid_is_rows_by_tasks_by_seeds_in_their_own_folders(tmp_path):
    suite = load_suite("table4")
    trials = plan(suite, scale="quick", seeds=(0, 3), tasks=["ant-no-contacts"], storage=tmp_path)
    assert [t.id for t in trials] == [
        "table4/quick/1-trajectory/ant-no-contacts/seed0",
        "table4/quick/1-trajectory/ant-no-contacts/seed3",
        "table4/quick/5-trajectories/ant-no-contacts/seed0",
        "table4/quick/5-trajectories/ant-no-contacts/seed3",
        "table4/quick/all-expert-dataset/ant-no-contacts/seed0",
        "table4/quick/all-expert-dataset/ant-no-contacts/seed3",
    ]
    assert trials[2].out == tmp_path / "table4/quick/5-trajectories/ant-no-contacts/seed0"
    assert trials[2].overrides == {"num_trajectories": 5}
    assert trials[4].overrides == {"num_trajectories": None}
    assert trials[0].labels == {"suite": "table4", "row": "1 trajectory", "scale": "quick"}
    paper = plan(
        suite, seeds=(0,), tasks=["ant-no-contacts"], rows=["5-trajectories"], storage=tmp_path
    )
    assert [t.id for t in paper] == ["table4/paper/5-trajectories/ant-no-contacts/seed0"]


def test_slugs():
    assert slugify("LWAIL+TD3 (original)") == "lwail-td3-original"
    assert slugify("TD3+Sigmoid reward") == "td3-sigmoid-reward"
    assert slugify("IQlearn_subsample") == "iqlearn-subsample"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"methods": ["bc"]}, "suite table4 has no row with method 'bc'; its methods: lwail"),
        ({"tasks": ["maze2d-medium"]}, "suite table4 has no task 'maze2d-medium'"),
        ({"rows": ["nope"]}, "suite table4 has no row 'nope'; its rows: '1 trajectory'"),
        ({"scale": "huge"}, "unknown scale 'huge'"),
    ],
)
def test_a_slice_that_matches_nothing_is_refused(kwargs, message, tmp_path):
    with pytest.raises(UserError) as info:
        plan(load_suite("table4"), storage=tmp_path, **kwargs)
    assert message in str(info.value)


GOOD = """
name = "NAME"
title = "t"
tasks = ["hopper"]
[[rows]]
label = "TD3"
method = "td3"
"""


def write_suite(tmp_path: Path, text: str, name: str = "mine") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace("NAME", name))
    return path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("tasks", "taks"), "mine.toml: unknown key 'taks'; valid: name, title, tasks"),
        (('method = "td3"', 'method = "td3"\nmethd = 1'), "row 'TD3': unknown key 'methd'; valid:"),
        (('method = "td3"', ""), "row 'TD3': missing key 'method' (or paper_only = true)"),
        (('"hopper"', '"hopper", "nope"'), "mine.toml: unknown task 'nope'; valid: hopper"),
        (('"hopper"', '"hopper", "hopper"'), "without repeats"),
        (("title", 'seeds = "0-x"\ntitle'), "bad seed range '0-x'"),
        (("title", "seeds = 3\ntitle"), "seeds must be a str, got 3"),
        (("title", 'scale = "huge"\ntitle'), "unknown scale 'huge'"),
        (('name = "NAME"', 'name = "other"'), "name 'other' must be the file's stem 'mine'"),
        (("title", 'columns = ["A", "B"]\ntitle'), "columns has 2 names for 1 tasks"),
        (('method = "td3"', 'method = "td3"\npaper_only = true'), "takes no method or options"),
        (('method = "td3"', 'method = "td3"\npaper = { ant = 1 }'), "unknown key 'paper'"),
        (('method = "td3"', 'method = "td3"\noptions = { seed = 1 }'), "options cannot set 'seed'"),
        (("[[rows]]", '[[rows]]\nlabel = "TD3"\nmethod = "td3"\n[[rows]]'), "share the label"),
        (('label = "TD3"', 'label = "TD3 "'), None),
        (('label = "TD3"', "label = [1]"), "rows[0]: label must be a str"),
        (("title = ", "title = = "), "mine.toml: not valid TOML"),
    ],
)
def test_bad_suite_files_are_refused_with_the_reason(tmp_path, edit, message):
    path = write_suite(tmp_path, GOOD.replace(*edit, 1))
    if message is None:
        assert load_suite(str(path)).rows[0].slug == "td3"
        return
    with pytest.raises(UserError) as info:
        load_suite(str(path))
    assert message in str(info.value)


def test_bad_options_are_refused_when_the_grid_is_planned(tmp_path):
    text = GOOD.replace('method = "td3"', 'method = "td3"\noptions = { td3.nope = 1 }')
    suite = load_suite(str(write_suite(tmp_path, text)))
    with pytest.raises(UserError, match=r"mine.toml: row 'TD3': options: unknown config field"):
        plan(suite, storage=tmp_path)
    text = GOOD.replace('method = "td3"', 'method = "td3"\noptions = { eval_episodes = 0 }')
    suite = load_suite(str(write_suite(tmp_path, text)))
    with pytest.raises(UserError, match="row 'TD3': options: eval_episodes must be a positive"):
        plan(suite, storage=tmp_path)
    text = GOOD.replace('method = "td3"', 'method = "nope"') + GOOD[GOOD.index("[[rows]]") :]
    text = text.replace('label = "TD3"\nmethod = "td3"', 'label = "Other"\nmethod = "td3"')
    suite = load_suite(str(write_suite(tmp_path, text)))
    with pytest.raises(UserError, match=r"not implemented yet: nope \(row 'TD3'\).*--methods td3"):
        plan(suite, storage=tmp_path)
    # Left out by the slice, an unimplemented row is no error.
    assert {t.row for t in plan(suite, methods=["td3"], storage=tmp_path)} == {"Other"}


def test_unknown_suites_and_files(tmp_path):
    valid = "valid: demo, evidence, figure8, figure9"
    with pytest.raises(UserError, match=f"unknown suite 'table99'; {valid}"):
        load_suite("table99")
    with pytest.raises(UserError, match="cannot read suite file"):
        load_suite(str(tmp_path / "none.toml"))
