"""Child processes, in one place and by platform: how a task's process is started in its own
group, killed with everything it started, and tied to its parent's life.

Linux (tested): a new session per child, ``killpg`` with SIGTERM then SIGKILL, and
``PR_SET_PDEATHSIG`` so a child dies with the thread that started it (a ``kill -9`` of the
sweep leaves no orphan still writing into its cell). macOS (expected, untested): the same
without the death signal. Windows (expected, untested): a new process group per child, killed
with ``TerminateProcess`` (the child alone: what it started itself is not reached).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys

POSIX = os.name == "posix"
LINUX = sys.platform.startswith("linux")
#: The signals that stop a child's group, gently first (POSIX); Windows has one way.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGKILL) if POSIX else (None,)


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: the child gets SIGKILL when the thread that started it dies."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def spawn(argv: list[str], env: dict, out) -> subprocess.Popen:
    """Start ``argv`` in a process group of its own, its output (stdout and stderr) to ``out``."""
    if POSIX:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True,
                                preexec_fn=_die_with_parent if LINUX else None)
    return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env,
                            creationflags=subprocess.CREATE_NEW_PROCESS_GROUP)


def kill(proc: subprocess.Popen, sig=None) -> None:
    """Signal ``proc``'s whole group (SIGKILL by default; a process already gone is no error)."""
    with contextlib.suppress(ProcessLookupError, PermissionError, OSError):
        if POSIX:
            os.killpg(proc.pid, signal.SIGKILL if sig is None else sig)
        else:
            proc.kill()


def killed(returncode: int) -> bool:
    """Whether a child's exit status says it was killed (SIGKILL on POSIX, TerminateProcess's 1
    on Windows, where a plain exit 1 reads the same)."""
    return returncode == -signal.SIGKILL if POSIX else returncode == 1


def died_of_signal(returncode: int) -> int | None:
    """The signal a POSIX child died of (None: it exited, or this is Windows)."""
    return -returncode if POSIX and returncode < 0 else None
