"""One writer per output: an exclusive lock held for the whole run.

`hold(path, what)` takes an exclusive `flock` on a lock file next to the output (``.<name>.lock``) and
holds it until the block ends; a second run on the same output (a second `sweep`, a `--force` or a
`--resume` while the first still writes, a `merge`) finds it taken and stops at once with `LockedError`
(exit 2) saying which process holds the file and since when, before it reads or writes anything. The
lock is the kernel's: it goes with the process (a killed run leaves no stale lock), and the lock file is
removed when the run ends.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import os
import socket
import sys
from pathlib import Path

from hosejax.errors import UserError

__all__ = ["LockedError", "hold", "lock_path"]


class LockedError(UserError):
    """Another process is writing the output: exit 2, nothing read or written."""


def lock_path(path: Path) -> Path:
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


def _holder(lock: Path) -> str:
    try:
        text = lock.read_text().strip()
    except OSError:
        text = ""
    return f" ({text})" if text else ""


@contextlib.contextmanager
def hold(path: Path, what: str = "hosejax run"):
    """Hold the exclusive lock of output `path` for the block (see the module docstring)."""
    lock = lock_path(path)
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise LockedError(
                f"{path} is being written by another {what}{_holder(lock)}; wait for it to end, "
                "or stop that process first (its lock is held until it exits)"
            ) from None
        try:  # the file may have been removed by its last holder after we opened it: retry
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        when = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        command = " ".join(["hosejax", *sys.argv[1:]])
        os.ftruncate(fd, 0)
        os.write(
            fd,
            f"process {os.getpid()} on {socket.gethostname()}, '{command}', since {when}".encode(),
        )
    except OSError:  # a full disk: the lock holds all the same, only without its note
        pass
    try:
        yield lock
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)
