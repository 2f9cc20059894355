"""One writer per run folder: an exclusive flock on `<folder>/.lock`, which names its holder.

The OS drops an flock when its process ends, however it ends (a crash, SIGKILL, Ctrl-C), so a
run folder whose status.json says `running` while its lock is free was interrupted
(`lwail.runs.run_state`). The lock file stays in the folder; only the lock comes and goes.
"""

from __future__ import annotations

import fcntl
import json
import os
import platform
import time
from pathlib import Path

from lwail.errors import UserError, no_space

LOCK_FILE = ".lock"
TRIES = 5
"""Attempts to take a lock before calling the folder in use: a reader's `holder` probe holds it
(shared) for microseconds, which must not read as another writer."""


def holder(folder: Path) -> str | None:
    """'pid N on HOST', the process writing in `folder`, or None if no process holds its lock."""
    path = Path(folder) / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _describe(path)
    finally:
        os.close(fd)  # and with it the shared lock, if the probe took it
    return None


def _describe(path: Path) -> str:
    try:
        owner = json.loads(path.read_text())
        return f"pid {owner['pid']} on {owner['host']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


def _same_file(fd: int, path: Path) -> bool:
    try:
        here, there = os.fstat(fd), os.stat(path)
    except FileNotFoundError:
        return False
    return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)


class FolderLock:
    """The exclusive lock on `<folder>/<name>` (`.lock`: the folder's one writer; another name:
    one writer of one file in it), from `acquire` to `release` or the process's end."""

    def __init__(self, folder: Path, name: str = LOCK_FILE) -> None:
        self.path = Path(folder) / name
        self.fd: int | None = None

    def acquire(self) -> None:
        """Take the lock and write our pid and host into the file, or raise a UserError that
        names the holder. The folder must exist."""
        for _ in range(TRIES):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:  # a folder or an unwritable file where the lock goes
                if no_space(exc) is not None:
                    raise
                raise UserError(
                    f"{self.path} cannot be opened as a lock file ({exc.strerror}); remove it"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                time.sleep(0.05)
                continue
            # A `--force` swap may have moved the folder between our open and our lock.
            if not _same_file(fd, self.path):
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, json.dumps({"pid": os.getpid(), "host": platform.node()}).encode())
            self.fd = fd
            return
        raise UserError(
            f"{self.path.parent} is in use by {_describe(self.path)} (one run writes a folder "
            "at a time); wait for it, or pass another --out"
        )

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
