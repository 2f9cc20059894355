"""Scales are what the config classes declare: each scale sets exactly the budgets in their
`SCALE_BUDGETS` tables (a class's, its bases', its nested configs'), and a table naming a field
or a scale that does not exist is refused instead of skipped."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import pytest

from lwail.bounds import ScaleBudgets
from lwail.config import SCALES, LWAILConfig, RunConfig, scale_budgets, scaled, with_overrides
from lwail.errors import UserError
from lwail.experiments.registry import all_methods


def value_at(config: Any, key: str) -> Any:
    for name in key.split("."):
        config = getattr(config, name)
    return config


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("name", sorted(all_methods()))
def test_a_scale_sets_the_declared_budgets_and_nothing_else(name, scale):
    method = all_methods()[name]
    paper, config = method.config("paper"), method.config(scale)
    budgets = scale_budgets(paper, scale)
    assert {key: value_at(config, key) for key in budgets} == budgets
    # the paper's value back at every key the scale sets gives the paper config
    restored = {key: value_at(paper, key) for key in budgets} | {"scale": "paper"}
    assert with_overrides(config, restored) == paper


def test_the_tables_merge_along_bases_and_into_nested_configs():
    budgets = scale_budgets(LWAILConfig(), "smoke")
    assert budgets["eval_episodes"] == 2  # RunConfig's
    assert budgets["learning_starts"] == 500  # OffPolicyConfig's
    assert budgets["icvf_steps"] == 100  # EncoderConfig's
    assert budgets["critic.update_every"] == 500  # CriticConfig's, nested
    assert budgets["pwdice.epochs"] == 1  # PWDICEConfig's, nested in EncoderConfig
    assert scale_budgets(LWAILConfig(), "paper") == {}


@dataclass(frozen=True)
class MistypedBudget(RunConfig):
    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {"smoke": {"eval_episode": 1}}


@dataclass(frozen=True)
class MistypedNestedBudget(LWAILConfig):
    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {"quick": {"critic.update_evry": 1}}


@dataclass(frozen=True)
class MistypedScale(RunConfig):
    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {"smoek": {"total_steps": 1}}


def test_a_scale_key_no_config_has_is_refused_naming_it_the_config_and_its_keys():
    with pytest.raises(UserError) as refused:
        scaled(MistypedBudget(), "smoke")
    assert str(refused.value) == (
        "MistypedBudget's smoke scale sets 'eval_episode', which is not one of its fields; "
        "its smoke keys: eval_episode, eval_episodes, eval_every, total_steps"
    )
    assert scaled(MistypedBudget(), "quick").total_steps == 200_000  # its quick table is sound
    with pytest.raises(UserError, match=r"^MistypedNestedBudget's quick scale sets "):
        scaled(MistypedNestedBudget(), "quick")


def test_a_table_naming_no_scale_is_refused_at_every_scale():
    with pytest.raises(UserError, match=r"^MistypedScale's SCALE_BUDGETS name the scale 'smoek'"):
        scaled(MistypedScale(), "paper")
