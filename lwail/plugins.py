"""What installed packages add to lwail through entry points (`lwail.experiments.registry` reads
the `lwail.methods` group, `lwail.tasks` the `lwail.tasks` group)."""

from __future__ import annotations

from collections.abc import Iterable
from importlib.metadata import entry_points
from typing import TypeVar

from lwail.errors import UserError

T = TypeVar("T")


def entry_point_objects(group: str, kind: type[T]) -> list[T]:
    """The objects the installed packages declare in the entry-point `group`: each entry point
    loads to one `kind` or a sequence of them; anything else is refused in one line."""
    found: list[T] = []
    for entry in entry_points(group=group):
        loaded = entry.load()
        objects = [loaded] if isinstance(loaded, kind) else loaded
        if not isinstance(objects, Iterable) or not all(isinstance(o, kind) for o in objects):
            raise UserError(
                f"entry point {entry.name} = {entry.value} ({group}) is not a "
                f"{kind.__module__}.{kind.__name__} nor a sequence of them"
            )
        found.extend(objects)
    return found


def has_plugins(group: str) -> bool:
    """Whether an installed package declares entry points in `group` (read from the packages'
    metadata, without importing them)."""
    return bool(entry_points(group=group))
