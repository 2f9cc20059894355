"""Every runnable method by name: this project's, listed here, and a user's own.

The project's come from the `METHODS` of each module that defines some, in the order
`lwail methods` prints them. A user's package adds methods without editing this project by
declaring an entry point in the `lwail.methods` group, e.g. in its pyproject.toml:

    [project.entry-points."lwail.methods"]
    my-method = "my_package.module:METHOD"

where the object is a `lwail.methods.Method` or a sequence of them. Entry points are read from
the installed packages' metadata in every process that looks a method up, so the Ray workers of
`lwail suite run` find them too. Tasks are extended the same way (`lwail.tasks`).
"""

from __future__ import annotations

import functools

from lwail.errors import UserError, choose
from lwail.experiments.plugins import entry_point_objects
from lwail.methods import Method

ENTRY_POINT_GROUP = "lwail.methods"


def builtin_methods() -> tuple[Method, ...]:
    """LWAIL, its ablations, then the baselines."""
    from baselines import imitation_optional, iqlearn, lwail_ppo, pwil, td3_env_reward, wdail
    from lwail import algorithm

    return (
        *algorithm.METHODS,
        *td3_env_reward.METHODS,
        *imitation_optional.imitation_methods(),
        *pwil.METHODS,
        *wdail.METHODS,
        *lwail_ppo.METHODS,
        *iqlearn.METHODS,
    )


def plugin_methods() -> list[Method]:
    """The methods the installed packages declare in the `lwail.methods` entry-point group."""
    return entry_point_objects(ENTRY_POINT_GROUP, Method)


@functools.cache
def all_methods() -> dict[str, Method]:
    """Name -> method: the project's, then the plugins'. A plugin may not reuse a name."""
    methods: dict[str, Method] = {}
    for method in (*builtin_methods(), *plugin_methods()):
        if method.name in methods:
            raise UserError(f"two methods are named {method.name!r}; rename the plugin's")
        methods[method.name] = method
    return methods


def get_method(name: str) -> Method:
    methods = all_methods()
    return methods[choose("method", name, tuple(methods))]
