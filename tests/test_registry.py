"""The registry of methods by name (lwail/experiments/registry.py)."""

from __future__ import annotations

import pytest

from lwail.errors import UserError
from lwail.experiments.registry import all_methods, get_method


def test_unknown_method_lists_the_valid_ones():
    with pytest.raises(UserError, match="unknown method 'nope'; valid: ") as error:
        get_method("nope")
    for name in ["bc", "gail", "airl", "gail-icvf", "lwail-ppo", "lwail", "td3"]:
        assert name in all_methods() and name in str(error.value)
