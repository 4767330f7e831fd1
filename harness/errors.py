"""The harness's own exceptions, and how a fault is told from a result.

Three kinds of trouble, three exits (see the documentation's engine/running page, *Guarantees*):

* :class:`ConfigError` - the user's input cannot be used (a sweep file, an option, a folder, a
  photograph, a model): exit 2, one line per problem, nothing written.
* :class:`EnvironmentFault` - the machine or the harness's own files failed (disk full, a
  permission changed, a cache entry that stays corrupt after it was recomputed): exit 1. It is
  never recorded as a cell's scientific outcome, so a rerun retries the cell.
* A scientific failure (no initial pair, too few points) is neither: it is a row of the table.
"""

from __future__ import annotations

import errno
import re
import shutil
from enum import StrEnum
from pathlib import Path

#: At most this many problems are listed; the rest are counted (a grid of aliases can make
#: millions of them from a few hundred bytes).
MAX_PROBLEMS = 40


class ConfigError(ValueError):
    """Input that cannot be used. ``problems`` holds one message per problem (at most
    :data:`MAX_PROBLEMS`, then a count of the rest)."""

    def __init__(self, problems: list[str]):
        problems = list(problems)
        if len(problems) > MAX_PROBLEMS:
            problems = problems[:MAX_PROBLEMS] + [f"... and {len(problems) - MAX_PROBLEMS} more problems"]
        self.problems = problems
        super().__init__("\n".join(self.problems))


class EnvironmentFault(RuntimeError):
    """The machine or the harness's own files failed; not a result, never cached as one."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, a batch scheduler's time limit, ``docker stop``), raised in the main
    thread like Ctrl-C's KeyboardInterrupt, so that a sweep stops its children and records nothing
    for the stopped work in the same way; the command then exits 143 instead of 130."""


class ReproducibilityWarning(RuntimeWarning):
    """Numbers computed in this process may differ in their last bits from the ones a sweep's
    cells compute (a library loaded before the harness could pin its code paths)."""


class CacheCorrupt(EnvironmentFault):
    """A cache entry that fails its integrity check (torn, truncated, edited or missing a part)."""

    def __init__(self, path: Path | str, why: str):
        self.path, self.why = Path(path), why
        super().__init__(f"{path}: {why}")


#: errno values that say the machine, not the science, failed.
_ENV_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO,
               errno.EMFILE, errno.ENFILE, errno.ENOMEM}
# What native libraries (SQLite inside COLMAP, OpenCV, zlib) say when the disk or permissions fail.
_ENV_TEXT = re.compile(r"no space left|disk is full|disk quota|read-only file system|permission denied|"
                       r"input/output error|cannot allocate memory|database or disk is full", re.I)
#: Below this much free space where a stage was writing, its failure is blamed on the disk.
LOW_SPACE_BYTES = 32 * 2**20


def is_environment_error(exc: BaseException, *folders: Path) -> bool:
    """Whether ``exc`` (raised by a stage writing under ``folders``) is the machine's fault.

    True for OSErrors of a full disk, a quota, a read-only or failing file system, a refused
    permission or exhausted descriptors; for MemoryError; for a native library's message saying
    the same; and for any failure while one of ``folders`` has almost no free space left (a
    library that turns ENOSPC into its own message is still caught).
    """
    if isinstance(exc, (EnvironmentFault, MemoryError)):
        return True
    if isinstance(exc, OSError) and exc.errno in _ENV_ERRNOS:
        return True
    if _ENV_TEXT.search(str(exc)):
        return True
    return full_disk(*folders) is not None


def full_disk(*folders: Path) -> Path | None:
    """The first of ``folders`` whose disk has less than :data:`LOW_SPACE_BYTES` free (None:
    none has, or none can be asked)."""
    for folder in folders:
        try:
            if shutil.disk_usage(folder).free < LOW_SPACE_BYTES:
                return Path(folder)
        except OSError:
            continue
    return None


#: Exit status and stderr prefix of a child task that hit an environment fault (EX_TEMPFAIL):
#: the worker writes them, the scheduler reads them.
FAULT_EXIT = 75
FAULT_PREFIX = "harness-environment-fault: "


class Status(StrEnum):
    """A cell's outcome, the table's ``status`` column (a ``str``: it compares, prints and
    serialises as its value)."""

    OK = "ok"
    FAILED = "failed"


class FailureKind(StrEnum):
    """Why a cell failed, the table's ``failure_kind`` column: the method failed on the images
    (a finding), or the process running it did (a fault to rerun)."""

    NONE = ""
    #: The pipeline ran and the method failed: too few views registered, no scale, no overlap.
    SCIENTIFIC = "scientific"
    #: The cell's process died, overran its timeout or ran out of memory.
    PROCESS = "process"
