"""What the machine can hold: the memory and disk checks made before anything is allocated.

Every size a user can ask for (grid points, samples per point, saved times, steps, joints, segments,
frames, starts, ...) is checked here against the memory this process may use and the disk space the
output needs, so that a size too large is refused at once with one line saying the limit and how to
split the work, instead of an allocation failing (a traceback, an XLA abort, a multi-GB file) later.

- `available_memory()`: the bytes this process may still allocate: the smallest of the memory the
  kernel reports available (``MemAvailable``), the cgroup's limit less its use (containers, batch
  jobs), and the address-space limit (``ulimit -v``) less what the process maps already.
  ``HOSEJAX_MEMORY_LIMIT`` (bytes, or with a suffix ``k``/``M``/``G``/``T``) sets a lower limit.
- `check_memory(what, nbytes, how)`: `SizeError` (exit 2) where `nbytes` exceed the share of it one
  array may take (`MEMORY_SHARE`).
- `check_count(what, value, most, how)`: `SizeError` where a count exceeds a hard limit.
- `free_disk(path)` and `check_disk(path, nbytes, what)`: `DiskSpaceError` (exit 1) where the
  folder of `path` has less free space than `nbytes`.
- `is_disk_full(err)`: whether an `OSError` (from the OS or from HDF5) means the disk is full.
- `no_hugepage_stalls()`: turn off numpy's transparent-huge-page hint where the kernel would stall
  on it (the commands that move much data call it first).
"""

from __future__ import annotations

import contextlib
import errno
import os
import resource
import shutil
from pathlib import Path

from hosejax.errors import EXIT_FAILURE, UserError

__all__ = [
    "SizeError",
    "DiskSpaceError",
    "MEMORY_SHARE",
    "available_memory",
    "check_memory",
    "check_count",
    "free_disk",
    "check_disk",
    "is_disk_full",
    "disk_full",
    "disk_full_is_one_line",
    "human_bytes",
]

#: the share of the available memory that one computation's arrays may take (the rest is for XLA's
#: temporaries, the interpreter and the other arrays alive at the same time)
MEMORY_SHARE = 0.5


class SizeError(UserError, ValueError):
    """A size larger than the machine can hold (memory) or than a hard limit: exit 2, one line."""


class DiskSpaceError(UserError, OSError):
    """Not enough free disk space for an output (found before writing, or when a write failed)."""

    exit_code = EXIT_FAILURE


def human_bytes(n: float) -> str:
    """'1.96 TB', '512 MB', '40 kB' (decimal units, as `df -H` prints them)."""
    n = float(n)
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def _parse_bytes(text: str) -> int | None:
    text = text.strip()
    scale = {"k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}
    factor = 1
    if text and text[-1].lower() in scale:
        factor, text = scale[text[-1].lower()], text[:-1]
    try:
        value = float(text) * factor
    except ValueError:
        return None
    return int(value) if value > 0 else None


def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().split()[0]
    except (OSError, IndexError):
        return None
    return int(text) if text.isdigit() else None


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_available() -> int | None:
    limit = _read_int("/sys/fs/cgroup/memory.max")  # cgroup v2 ("max" reads as None)
    used = _read_int("/sys/fs/cgroup/memory.current")
    if limit is None:
        limit = _read_int("/sys/fs/cgroup/memory/memory.limit_in_bytes")  # cgroup v1
        used = _read_int("/sys/fs/cgroup/memory/memory.usage_in_bytes")
        if limit is not None and limit >= 1 << 60:  # v1's "no limit"
            limit = None
    if limit is None:
        return None
    return max(0, limit - (used or 0))


def _address_space_available() -> int | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    mapped = 0
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                mapped = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return max(0, soft - mapped)


def available_memory() -> int:
    """The bytes this process may still allocate (see the module docstring); at least 1."""
    found = [_meminfo_available(), _cgroup_available(), _address_space_available()]
    limit = os.environ.get("HOSEJAX_MEMORY_LIMIT")
    if limit:
        found.append(_parse_bytes(limit))
    known = [n for n in found if n is not None]
    return max(1, min(known)) if known else 1 << 34


def check_memory(what: str, nbytes: float, how: str) -> None:
    """Refuse (`SizeError`) `what` when its arrays (`nbytes`) exceed `MEMORY_SHARE` of the available
    memory; `how` says how to make it smaller (e.g. "lower num or split the axis into several runs")."""
    have = available_memory()
    if nbytes > MEMORY_SHARE * have:
        raise SizeError(
            f"{what} needs {human_bytes(nbytes)} of memory, more than this machine can hold "
            f"({human_bytes(have)} available, at most {MEMORY_SHARE:.0%} of it for one computation); {how}"
        )


def check_count(what: str, value: int, most: int, how: str) -> None:
    """Refuse (`SizeError`) a count above its hard limit `most`."""
    if value > most:
        raise SizeError(f"{what} is {value:,}, more than the {most:,} hosejax allows; {how}")


def free_disk(path: Path) -> int:
    """Free bytes for an unprivileged user in the folder that holds (or will hold) `path`."""
    folder = Path(path).resolve().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return shutil.disk_usage(folder).free


def check_disk(path: Path, nbytes: float, what: str = "the result") -> None:
    """Refuse (`DiskSpaceError`) to write `what` (`nbytes`) at `path` when its folder has less free
    space."""
    free = free_disk(path)
    if nbytes > free:
        raise DiskSpaceError(
            f"{path}: {what} needs {human_bytes(nbytes)} of disk space and "
            f"{Path(path).resolve().parent} has {human_bytes(free)} free; free "
            f"{human_bytes(nbytes - free)} or write it elsewhere (--out)"
        )


def is_disk_full(err: BaseException) -> bool:
    """Whether `err` says the disk is full (an OSError with ENOSPC/EDQUOT, or HDF5's text for it)."""
    if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    text = str(err)
    return "No space left on device" in text or "errno = 28" in text or "Disk quota" in text


def disk_full(path: Path, consequence: str, needs: float | None = None) -> DiskSpaceError:
    """The one-line error for a write to `path` that found the disk full: '<path>: the disk is full
    (<free> free[, it needs <needs>]); <consequence>'."""
    needed = f", it needs {human_bytes(needs)}" if needs else ""
    return DiskSpaceError(
        f"{path}: the disk is full ({human_bytes(free_disk(path))} free{needed}); {consequence}"
    )


@contextlib.contextmanager
def disk_full_is_one_line(path: Path, consequence: str, needs: float | None = None):
    """Turn a full-disk `OSError` raised in the block into `disk_full(path, consequence, needs)`."""
    try:
        yield
    except OSError as err:
        if not is_disk_full(err):
            raise
        raise disk_full(path, consequence, needs) from None


def no_hugepage_stalls() -> bool:
    """Turn off numpy's transparent-huge-page hint (MADV_HUGEPAGE on every large array) where the
    Linux kernel compacts memory for such pages when they are first touched (THP "defrag" set to
    "always" or "madvise"); returns whether it did.

    The commands that move much data through fresh arrays call it first (`hosejax koopman`: a few GB
    of snapshots and modes; `hosejax sweep`: every chunk's results fetched to the host), since on such
    a kernel each 2 MB page waits for compaction. Measured on the 2-core test machine: the first touch
    of a 1 GB array took 2.4 s with the hint and 0.7 s without, reading the 1.4 GB snapshot file of
    4096 trials 5.8 s (of which 0.3 s reading the data into memory already touched), and a sweep of
    10^6 equilibrium points wrote its HDF5 file at a median 2.7 x 10^6 points/s with the hint and
    3.55 x 10^6 without (5 runs each). Without the hint the kernel maps 4 kB pages (still huge pages
    under defrag "always"). It changes numpy's behaviour for the whole process."""
    try:
        with open("/sys/kernel/mm/transparent_hugepage/defrag") as f:
            mode = f.read()
        from numpy._core.multiarray import _set_madvise_hugepage
    except (OSError, ImportError):
        return False
    if "[always]" not in mode and "[madvise]" not in mode:
        return False
    _set_madvise_hugepage(False)
    return True
