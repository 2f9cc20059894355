"""Seed ranges and typed config overrides, from the command line and from suite files."""

from __future__ import annotations

import pytest

from lwail.config import LWAILConfig
from lwail.errors import UserError
from lwail.parsing import parse_seeds, parse_set, typed_overrides


@pytest.mark.parametrize(
    ("text", "seeds"),
    [
        ("0-4", (0, 1, 2, 3, 4)),
        ("0,2,5", (0, 2, 5)),
        ("3", (3,)),
        ("0-2,7", (0, 1, 2, 7)),
        ("2,1,1", (1, 2)),
        (" 1 - 2 ", (1, 2)),
    ],
)
def test_seed_ranges(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "bad seed range ''"),
        ("4-1", "runs backwards"),
        ("a", "expected seeds >= 0"),
        ("0-", "like 0-4, 0,2,5 or 3"),
        ("-1", "bad seed range"),
        ("1,,2", "cannot read ''"),
        ("1.5", "bad seed range"),
    ],
)
def test_malformed_seed_ranges_say_why(text, message):
    with pytest.raises(UserError, match="bad seed range") as info:
        parse_seeds(text)
    assert message in str(info.value)


def test_suite_values_are_typed_like_set_values():
    config = LWAILConfig()
    values = {
        "num_trajectories": "all",
        "subsample": 10,
        "critic": {"lr": 1, "input_form": "difference"},
        "td3.hidden": [64, 64],
        "expert_dataset": "lwail/halfcheetah-mismatch/expert-v0",
    }
    typed = typed_overrides(values, config, "t.toml: row 'x'")
    assert typed == {
        "num_trajectories": None,
        "subsample": 10,
        "critic.lr": 1.0,
        "critic.input_form": "difference",
        "td3.hidden": (64, 64),
        "expert_dataset": "lwail/halfcheetah-mismatch/expert-v0",
    }
    assert isinstance(typed["critic.lr"], float)
    items = ["num_trajectories=all", "critic.lr=1", "critic.input_form=difference"]
    text = parse_set(items, config)
    assert {k: typed[k] for k in text} == text


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"nope": 1}, "unknown config field 'nope'; valid: "),
        ({"critic": {"nope": 1}}, "unknown config field 'critic.nope'"),
        ({"subsample": 1.5}, "subsample = 1.5 is not a int"),
        ({"subsample": True}, "subsample = True is not a int"),
        ({"critic.input_form": "sum"}, "'sum' is not one of concat, difference"),
        ({"td3.hidden": [64, "a"]}, "is not a tuple"),
        ({"subsample": "ten"}, "cannot read 'ten'"),
    ],
)
def test_bad_suite_values_name_the_place_and_the_field(values, message):
    with pytest.raises(UserError) as info:
        typed_overrides(values, LWAILConfig(), "t.toml: row 'x': options")
    assert "t.toml: row 'x': options" in str(info.value)
    assert message in str(info.value)
