"""The package's layout explains itself: module names unique across lwail/ and baselines/, and
none a letter away from another."""

from __future__ import annotations

import itertools
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def module_names() -> list[str]:
    files = [*(REPO / "lwail").rglob("*.py"), *(REPO / "baselines").glob("*.py")]
    return [f.stem for f in files if f.stem not in {"__init__", "__main__"}]


def one_edit_apart(a: str, b: str) -> bool:
    """a and b differ by one inserted, deleted or replaced letter."""
    if abs(len(a) - len(b)) > 1 or a == b:
        return False
    if len(a) == len(b):
        return sum(x != y for x, y in zip(a, b, strict=True)) == 1
    short, long = sorted((a, b), key=len)
    return any(long[:i] + long[i + 1 :] == short for i in range(len(long)))


def test_module_names_are_unique_and_not_a_letter_apart():
    names = module_names()
    assert len(names) > 40  # the tree was read
    assert sorted(n for n in set(names) if names.count(n) > 1) == []
    close = [
        (a, b) for a, b in itertools.combinations(sorted(set(names)), 2) if one_edit_apart(a, b)
    ]
    assert close == []


def test_one_edit_apart_tells_near_names():
    assert one_edit_apart("buffer", "buffers") and one_edit_apart("method", "methods")
    assert not one_edit_apart("runs", "runner") and not one_edit_apart("td3", "td3")
