"""The registry of methods by name (lwail/experiments/registry.py)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from lwail.errors import UserError
from lwail.experiments.registry import all_methods, get_method


def test_unknown_method_lists_the_valid_ones():
    with pytest.raises(UserError, match="unknown method 'nope'; valid: ") as error:
        get_method("nope")
    for name in ["bc", "gail", "airl", "gail-icvf", "lwail-ppo", "lwail", "td3"]:
        assert name in all_methods() and name in str(error.value)


@pytest.mark.parametrize(
    ("method", "loads", "does_not_load"),
    [
        ("lwail", ("lwail.algorithm",), ("baselines", "imitation")),
        ("td3", ("baselines.td3_env_reward",), ("lwail.algorithm", "baselines.wdail", "imitation")),
        ("gail", ("baselines.imitation_methods", "imitation"), ("baselines.wdail",)),
    ],
)
def test_naming_a_method_imports_its_module_alone(method, loads, does_not_load):
    # a fresh interpreter: this one has imported every method's module already
    code = (
        "import sys\n"
        "from lwail.experiments.registry import get_method\n"
        f"get_method({method!r})\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    modules = set(result.stdout.split())
    assert all(name in modules for name in loads)
    for prefix in does_not_load:
        assert not any(m == prefix or m.startswith(prefix + ".") for m in modules), prefix
