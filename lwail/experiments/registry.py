"""Every runnable method by name: this project's and a user's own, each loaded when first used.

The project's are listed in `METHODS` with the module that defines each (in that module's
`METHODS`); naming one imports its module alone, so `lwail train lwail` never imports SB3's PPO
baselines nor `imitation`, and `lwail --help` builds its choices without importing torch. A
user's package adds methods without editing this project by declaring an entry point in the
`lwail.methods` group, e.g. in its pyproject.toml:

    [project.entry-points."lwail.methods"]
    my-method = "my_package.module:METHOD"

where the object is a `lwail.methods.Method` or a sequence of them. Entry points are read from
the installed packages' metadata in every process that looks a method up, so the Ray workers of
`lwail suite run` find them too. Tasks are extended the same way (`lwail.tasks`).
tests/test_cli.py holds the listing to the methods their modules define.
"""

from __future__ import annotations

import functools
import importlib
from typing import TYPE_CHECKING, NamedTuple

from lwail.errors import UserError, choose
from lwail.plugins import entry_point_objects, has_plugins

if TYPE_CHECKING:
    from lwail.methods import Method

ENTRY_POINT_GROUP = "lwail.methods"


class MethodListing(NamedTuple):
    """A method's line in `lwail methods`."""

    name: str
    module: str
    """The module whose `METHODS` defines it, imported only when the method is used."""
    description: str
    batched: bool
    """It trains several seeds in one process (`lwail train --seeds`)."""


METHODS = (
    MethodListing(
        "lwail",
        "lwail.algorithm",
        "LWAIL: ICVF embedding, Wasserstein critic, sigmoid pseudo-reward, TD3 (Algorithm 1)",
        True,
    ),
    MethodListing(
        "lwail-pwdice",
        "lwail.algorithm",
        "LWAIL with PW-DICE's contrastive embedding, pretrained on random data (Table 5)",
        True,
    ),
    MethodListing(
        "lwail-curl",
        "lwail.algorithm",
        "LWAIL with CURL's contrastive embedding, trained online during RL (Table 5)",
        True,
    ),
    MethodListing(
        "lwail-noemb",
        "lwail.algorithm",
        "LWAIL with no embedding: the critic sees raw states (Table 5)",
        True,
    ),
    MethodListing("td3", "baselines.td3_env_reward", "TD3 on the true reward (Table 10)", True),
    MethodListing(
        "td3-sigmoid", "baselines.td3_env_reward", "TD3 on sigmoid(true reward) (Table 10)", True
    ),
    MethodListing(
        "bc", "baselines.imitation_optional", "BC (imitation), tuned hyperparameters (B.4)", False
    ),
    MethodListing(
        "gail", "baselines.imitation_optional", "GAIL (imitation), PPO generator (B.4)", False
    ),
    MethodListing(
        "airl", "baselines.imitation_optional", "AIRL (imitation), PPO generator (B.4)", False
    ),
    MethodListing(
        "gail-icvf",
        "baselines.imitation_optional",
        "GAIL with a state-only discriminator on frozen ICVF embeddings (Table 8)",
        False,
    ),
    MethodListing(
        "pwil",
        "baselines.pwil",
        "PWIL as the paper ran it (Kaixhin's defaults, B.4): SAC, state-action atoms, expert "
        "transitions in every batch",
        False,
    ),
    MethodListing(
        "pwil-td3-states",
        "baselines.pwil",
        "PWIL's reward on state atoms, LWAIL's TD3, no expert replay (LWAIL but for the reward)",
        False,
    ),
    MethodListing(
        "wdail",
        "baselines.wdail",
        "WDAIL: Wasserstein critic on (s, a), exp(D) reward, PPO generator (B.4)",
        False,
    ),
    MethodListing(
        "wdail-icvf",
        "baselines.wdail",
        "WDAIL whose critic sees frozen ICVF embeddings (Table 8)",
        False,
    ),
    MethodListing(
        "lwail-ppo", "baselines.lwail_ppo", "LWAIL with SB3's PPO in place of TD3 (Table 7)", False
    ),
    MethodListing(
        "iqlearn",
        "baselines.iqlearn",
        "IQ-Learn: inverse soft-Q with the chi^2 regularizer, SAC actor (B.4)",
        False,
    ),
    MethodListing(
        "iqlearn-icvf",
        "baselines.iqlearn",
        "IQ-Learn whose Q sees frozen ICVF embeddings (Table 8)",
        False,
    ),
)
"""The project's methods, in the order `lwail methods` prints them."""


LOADED: dict[str, Method] = {}
"""Name -> method, filled as modules load: every method once `all_methods` has run."""


def load_module_methods(module: str) -> None:
    for method in importlib.import_module(module).METHODS:
        LOADED.setdefault(method.name, method)


def plugin_methods() -> list[Method]:
    """The methods the installed packages declare in the `lwail.methods` entry-point group."""
    from lwail.methods import Method

    return entry_point_objects(ENTRY_POINT_GROUP, Method)


@functools.cache
def all_methods() -> dict[str, Method]:
    """Name -> method, every one loaded: the project's in `METHODS`'s order, then the plugins'.
    A plugin may not reuse a name."""
    for module in dict.fromkeys(listing.module for listing in METHODS):
        load_module_methods(module)
    ordered = {listing.name: LOADED[listing.name] for listing in METHODS}
    for method in plugin_methods():
        if method.name in ordered:
            raise UserError(f"two methods are named {method.name!r}; rename the plugin's")
        ordered[method.name] = method
    LOADED.clear()
    LOADED.update(ordered)
    return LOADED


def get_method(name: str) -> Method:
    """The method `name`, importing only its module where it is the project's."""
    if name not in LOADED:
        module = next((m.module for m in METHODS if m.name == name), None)
        if module is None:
            all_methods()
        else:
            load_module_methods(module)
    return LOADED[choose("method", name, tuple(LOADED))]


def method_listings() -> tuple[MethodListing, ...]:
    """Every method's line, the plugins' included (which imports them)."""
    if not has_plugins(ENTRY_POINT_GROUP):
        return METHODS
    return tuple(
        MethodListing(m.name, m.train.__module__, m.description, m.reward is not None)
        for m in all_methods().values()
    )


def method_names() -> tuple[str, ...]:
    return tuple(listing.name for listing in method_listings())
