"""Files that someone hands harness (a sweep, a targets file, a mesh, a dense cloud, a
photograph, a results folder's records): regular files only, read within a size bound.

A FIFO, a device (``/dev/zero``) or a socket blocks or never ends when read, so every input is
checked with :func:`regular_file` before anything opens it, including the files a third-party
reader would open itself (an OBJ's ``mtllib``, a texture). :func:`read_bounded` opens without
blocking, checks again on the open descriptor (the name may have been swapped in between) and
reads at most its bound. Both raise :class:`~harness.errors.ConfigError`: bad input, exit 2.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import ConfigError

#: The largest text input harness reads whole (a sweep, a rig, a targets file, a record).
MAX_TEXT_BYTES = 16 * 2**20


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder")):
        if test(mode):
            return name
    return "not a regular file"


def regular_file(path: Path | str, what: str = "a file") -> Path:
    """``path`` when it is a regular file (a link to one is followed); ConfigError naming it and
    what it is instead (missing, a folder, a FIFO, a device, a socket). Opens nothing."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror}; expected {what}"]) from None
    if not stat.S_ISREG(mode):
        raise ConfigError([f"{path}: is {_kind(mode)}; expected {what} (a regular file)"])
    return path


def read_bounded(path: Path | str, max_bytes: int = MAX_TEXT_BYTES, what: str = "a file") -> bytes:
    """The bytes of regular file ``path``, at most ``max_bytes`` of them; ConfigError when it is
    not a regular file, cannot be read, or is larger (nothing more than the bound is read)."""
    path = regular_file(path, what)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror}; expected {what}"]) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # swapped for a FIFO between the check and the open
            raise ConfigError([f"{path}: is {_kind(st.st_mode)}; expected {what} (a regular file)"])
        if st.st_size > max_bytes:
            raise ConfigError([f"{path}: {st.st_size} bytes; {what} is at most {max_bytes} bytes"])
        chunks, left = [], max_bytes + 1
        while left > 0:
            block = os.read(fd, min(left, 1 << 20))
            if not block:
                break
            chunks.append(block)
            left -= len(block)
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror}; expected {what}"]) from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        raise ConfigError([f"{path}: more than {max_bytes} bytes; {what} is at most {max_bytes} bytes"])
    return data
