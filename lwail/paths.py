"""Where generated files live: one cache folder, outside version control."""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def cache_dir() -> Path:
    """`$LWAIL_CACHE`, else `<project>/.cache` (git-ignored): generated assets and datasets."""
    return Path(os.environ.get("LWAIL_CACHE") or PROJECT_ROOT / ".cache")
