"""Where generated files live: one cache folder, outside version control."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def cache_dir() -> Path:
    """`$LWAIL_CACHE`, else `<project>/.cache` (git-ignored): generated assets and datasets."""
    return Path(os.environ.get("LWAIL_CACHE") or PROJECT_ROOT / ".cache")


@contextmanager
def data_home(home: Path) -> Iterator[None]:
    """Point the data layer (and, through the runner, every trial) at `home`: the cache at
    `home`, Minari datasets at `home/minari`; restored on exit."""
    names = {"LWAIL_CACHE": home, "MINARI_DATASETS_PATH": home / "minari"}
    saved = {name: os.environ.get(name) for name in names}
    os.environ.update({name: str(path) for name, path in names.items()})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
