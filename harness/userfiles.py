"""Files that someone hands harness (a sweep, a targets file, a mesh, a dense cloud, a
photograph, a results folder's records): regular files only, read within a size bound.

A FIFO, a device (``/dev/zero``) or a socket blocks or never ends when read, so every input is
checked with :func:`regular_file` before anything opens it, including the files a third-party
reader would open itself (an OBJ's ``mtllib``, a texture). :func:`read_bounded` opens without
blocking, checks again on the open descriptor (the name may have been swapped in between) and
reads at most its bound. Both raise :class:`~harness.errors.ConfigError`: bad input, exit 2.

YAML is read with :func:`load_yaml`: PyYAML's safe loader (no tags that construct objects),
duplicate keys refused, and the document's size and depth bounded before it is composed.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from harness.errors import ConfigError


def show_value(value: Any, width: int = 60) -> str:
    """``repr`` cut to ``width`` characters, so a message never quotes a megabyte back."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 5] + " ...]"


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


# --------------------------------------------------------------------------------------------
# YAML


#: A sweep file larger than this is refused before it is parsed.
MAX_FILE_BYTES = 1 << 20
#: Values (scalars, lists and mappings) a sweep document may hold once YAML aliases are expanded.
MAX_DOCUMENT_NODES = 100_000
MAX_DOCUMENT_DEPTH = 32


class StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader (no Python objects), stricter where a sweep file needs it: a
    repeated key is an error instead of the last one silently winning, and ``1e-3`` is a number
    (YAML 1.2) instead of the string YAML 1.1 makes of it."""


def mapping_without_duplicates(loader: StrictLoader, node, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {show_value(key)} (first given on line {seen[key]})", key_node.start_mark)
            seen[key] = key_node.start_mark.line + 1
        except TypeError:  # an unhashable key; construct_mapping reports it
            continue
    return loader.construct_mapping(node, deep=deep)


def load_yaml(text: str, max_depth: int = MAX_DOCUMENT_DEPTH) -> Any:
    """Parse YAML text with :class:`StrictLoader`; raises ``yaml.YAMLError``, also for a
    document nested deeper than ``max_depth``. The depth is counted on PyYAML's event stream,
    which is read without recursion, before the (recursive) composer builds anything: a file
    of 5000 nested brackets is a message, not a RecursionError."""
    depth = 0
    for event in yaml.parse(text, Loader=StrictLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > max_depth:
                mark = event.start_mark
                raise yaml.YAMLError(f"nested deeper than {max_depth} levels (line {mark.line + 1}, column "
                                     f"{mark.column + 1}); no harness file nests that deep")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
    return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - StrictLoader is a SafeLoader


def check_size(document: Any, source: str, max_nodes: int = MAX_DOCUMENT_NODES,
               max_depth: int = MAX_DOCUMENT_DEPTH) -> None:
    """Refuse a document that expands (YAML aliases share nodes) past ``max_nodes`` values or
    nests deeper than ``max_depth``, before anything walks it for real."""
    count = 0
    stack = [(document, 0)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > max_nodes:
            raise ConfigError([f"{source}: expands to more than {max_nodes} values (YAML anchors and "
                               f"aliases are expanded); a sweep file is a few dozen options"])
        if depth > max_depth:
            raise ConfigError([f"{source}: nested deeper than {max_depth} levels"])
        if isinstance(node, dict):
            stack.extend((v, depth + 1) for kv in node.items() for v in kv)
        elif isinstance(node, list):
            stack.extend((v, depth + 1) for v in node)


def read_yaml_file(path: Path, what: str = "a sweep file") -> Any:
    """A YAML file's document, read with every guard of a sweep file (size, encoding, strict
    safe loading, expanded size); ConfigError naming the file otherwise."""
    pass

    path = Path(path)
    try:
        if path.is_dir():
            raise ConfigError([f"{path}: is a folder; expected {what} (YAML)"])
        text = read_bounded(path, MAX_FILE_BYTES, what).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError([f"{path}: not UTF-8 text (byte {exc.start}); {what} is YAML"]) from None
    try:
        document = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError([f"{path}: not valid YAML: {' '.join(str(exc).split())}"]) from None
    check_size(document, str(path))
    return document


StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping_without_duplicates)
# YAML 1.1 reads 1e-3 as a string; a sweep's numbers are read as YAML 1.2 does.
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))
