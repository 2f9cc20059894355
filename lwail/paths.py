"""Where files live: what the package ships, and what it makes.

Shipped (suites, the paper's tables, the bundled expert and encoders) is read from the installed
package with importlib.resources, so a wheel reads its own copy. Made (results, datasets,
encoders a user trains) goes to the working directory, or where the environment says: the
package's folder is never written to.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from importlib.resources import files
from pathlib import Path

PACKAGE_DIR = Path(str(files("lwail")))
"""The installed package (a folder: pip installs wheels unzipped); in a clone, `lwail/`."""


def package_file(*parts: str) -> Path:
    """A file or folder the package ships: `package_file("suites", "demo.toml")`."""
    return PACKAGE_DIR.joinpath(*parts)


def relative_to_cwd(path: Path) -> Path:
    """`path` relative to the working directory if inside it (a report names no machine's
    local path), else as it is."""
    resolved = path.resolve()
    cwd = Path.cwd().resolve()
    return resolved.relative_to(cwd) if resolved.is_relative_to(cwd) else path


def cache_dir() -> Path:
    """`$LWAIL_CACHE`, else `.cache` in the working directory (git-ignored in a clone):
    generated assets and datasets."""
    return Path(os.environ.get("LWAIL_CACHE") or Path.cwd() / ".cache")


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
