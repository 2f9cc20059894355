"""Atomic file writes: a reader sees either the old file, the complete new one, or none."""

from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from lwail.errors import UserError


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it onto `path` only if the block succeeds.
    A writer failing on a full disk raises OSError ENOSPC, whatever it raised itself."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file private (0600); the result gets a new file's usual mode
        tmp_path.chmod(0o666 & ~current_umask())
        os.replace(tmp_path, path)
    except Exception as exc:
        # torch.save reports a full disk as a RuntimeError ("unexpected pos ...")
        if not isinstance(exc, OSError) and shutil.disk_usage(path.parent).free < FULL_DISK:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path)) from exc
        raise
    finally:
        tmp_path.unlink(missing_ok=True)


FULL_DISK = 1 << 20
"""Free bytes below which a filesystem counts as full (a failed write's own file held open)."""


def current_umask() -> int:
    """The process's umask (reading it means setting it: it is put back at once)."""
    umask = os.umask(0o077)
    os.umask(umask)
    return umask


def write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json(path: str | os.PathLike[str], obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")


def write_with(path: str | os.PathLike[str], writer: Callable[[Path], None]) -> None:
    """Write through `writer(tmp_path)` (for torch.save, np.savez, ...), then rename."""
    with atomic_path(path) as tmp:
        writer(tmp)


def check_writable_folder(path: str | os.PathLike[str], what: str) -> None:
    """Refuse, with a UserError naming `what`, a folder that cannot be made or written to: a
    file in its place or above it, a parent this process cannot write in, a name the
    filesystem cannot hold (`check_names`)."""
    _check_writable(Path(path), what, folder=True)


def check_writable_file(path: str | os.PathLike[str], what: str) -> None:
    """Refuse, as `check_writable_folder` does, a file that cannot be written: also a folder in
    its place."""
    _check_writable(Path(path), what, folder=False)


def _check_writable(path: Path, what: str, folder: bool) -> None:
    """Refuse `path` (a folder, or a file in one) unless it can be made and written. Tried with
    a temporary file, the one test that root's permissions and read-only mounts answer truly."""
    existing = path if folder else path.parent
    # os.path.exists, not Path.exists: a name too long to stat counts as absent, not an error
    while not os.path.exists(existing) and existing != existing.parent:
        existing = existing.parent
    check_names(path, existing, what)
    if not existing.is_dir():
        raise UserError(f"{what} {path}: {existing} is a file, not a folder")
    if not folder and path.is_dir():
        raise UserError(f"{what} {path} is a folder; name a file")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise UserError(f"{what} {path}: cannot write in {existing} ({exc.strerror})") from None


def check_names(path: Path, existing: Path, what: str) -> None:
    """Refuse a path the filesystem of `existing` (its deepest existing folder) cannot hold: a
    name longer than its NAME_MAX bytes, or a whole path longer than its PATH_MAX."""
    name_max = os.pathconf(existing, "PC_NAME_MAX")
    for name in path.parts:
        size = len(os.fsencode(name))
        if size > name_max:
            raise UserError(
                f"{what}: the name {name[:24]}... is {size} bytes long; this filesystem holds "
                f"names of up to {name_max}"
            )
    path_max = os.pathconf(existing, "PC_PATH_MAX")
    size = len(os.fsencode(path.absolute()))
    if size >= path_max:  # PATH_MAX counts the terminating NUL
        raise UserError(
            f"{what}: the path {str(path)[:24]}... is {size} bytes long; this filesystem holds "
            f"paths of up to {path_max - 1}"
        )
