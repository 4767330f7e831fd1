"""Point clouds on disk: the harness's own PLY (each point with the view and pixel it came from)
and any other tool's vertices, read with every declared size checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class DenseCloud:
    """Fused dense points in the model's frame, with where each came from."""

    xyz: np.ndarray  # (N, 3) float64
    rgb: np.ndarray  # (N, 3) uint8
    view: np.ndarray  # (N,) int32: index into ``names``
    pixel: np.ndarray  # (N, 2) float32: pixel centre (u, v) in that image, COLMAP's convention
    names: tuple[str, ...]  # the images, in ring order
    image_size: tuple[int, int]  # (width, height) of the images the depth came from
    seconds: dict[str, float] = field(default_factory=dict)
    backend: str = "sgbm"

    def __len__(self) -> int:
        return len(self.xyz)


# --------------------------------------------------------------------------------------------
# Files and the stage


_PLY_FIELDS = (("x", "float"), ("y", "float"), ("z", "float"), ("red", "uchar"), ("green", "uchar"),
               ("blue", "uchar"), ("view", "int"), ("u", "float"), ("v", "float"))
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "<i2", "int16": "<i2",
              "ushort": "<u2", "uint16": "<u2", "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4",
              "float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8"}
#: Byte order of each PLY format ('=' for ASCII, whose values are text).
_PLY_ORDER = {"ascii": "=", "binary_little_endian": "<", "binary_big_endian": ">"}
#: read_ply refuses a file declaring more points than this (a damaged or hostile header).
MAX_PLY_POINTS = 200_000_000
#: The largest PLY file read: MAX_PLY_POINTS of x, y, z, colour, view and pixel, and its header.
MAX_PLY_BYTES = 8 * 2**30


def write_ply(path: Path, cloud: DenseCloud) -> None:
    """Binary little-endian PLY: x y z (float32), red green blue, and the source of each point:
    ``view`` (index into the views named in the header's ``comment harness`` line, a JSON
    object with the image size too) and ``u v`` (its pixel there)."""
    import json

    from harness.store.integrity import atomic_write_bytes

    n = len(cloud)
    rec = np.empty(n, dtype=[(name, _PLY_TYPES[t]) for name, t in _PLY_FIELDS])
    for k, name in enumerate("xyz"):
        rec[name] = cloud.xyz[:, k]
    for k, name in enumerate(("red", "green", "blue")):
        rec[name] = cloud.rgb[:, k]
    rec["view"], rec["u"], rec["v"] = cloud.view, cloud.pixel[:, 0], cloud.pixel[:, 1]
    meta = json.dumps({"views": list(cloud.names), "image_size": list(cloud.image_size), "backend": cloud.backend})
    header = (f"ply\nformat binary_little_endian 1.0\ncomment harness {meta}\nelement vertex {n}\n"
              + "".join(f"property {t} {name}\n" for name, t in _PLY_FIELDS) + "end_header\n")
    atomic_write_bytes(Path(path), header.encode() + rec.tobytes())


def read_ply(path: Path) -> DenseCloud:
    """A point cloud from a PLY file: this stage's own (with each point's source) or any other
    tool's vertices with x, y, z (ASCII, binary little- or big-endian, LF or CRLF line ends, other
    elements such as a camera before the vertices or faces after them; COLMAP's fused.ply,
    Meshroom's, Open3D's, MeshLab's). Points without a recorded source have view -1. Raises
    ValueError on anything else; nothing in the file is executed or trusted beyond its declared
    sizes."""
    from harness.errors import ConfigError
    from harness.userfiles import read_bounded

    try:  # a FIFO or a device (/dev/zero) is refused before it is opened; the read is bounded
        raw = read_bounded(path, MAX_PLY_BYTES, "a PLY point cloud")
    except ConfigError as exc:
        raise ValueError(exc.problems[0]) from None
    fmt, meta, elements, offset = _ply_header(raw, path)
    body = raw[offset:]
    for element in elements:
        if element.name == "vertex":
            data = _ply_vertices(body, element, fmt, path)
            return _ply_cloud(data, _harness_comment(meta, path), path)
        body = _skip_element(body, element, fmt, path)
    raise ValueError(f"{path}: no vertex element")


@dataclass
class _Element:
    """One ``element`` of a PLY header: its name, count and properties (a list property's
    type is ``(count type, item type)``)."""

    name: str
    count: int
    properties: list = field(default_factory=list)


def _ply_header(raw: bytes, path) -> tuple[str, dict, list[_Element], int]:
    """The header's format, ``comment harness`` object, elements, and where the data begins."""
    import json
    import re

    found = re.search(rb"end_header\r?\n", raw[:65536 + 16])
    if not raw.startswith((b"ply\n", b"ply\r\n")) or found is None:
        raise ValueError(f"{path}: not a PLY file")
    fmt, meta, elements = None, {}, []
    for line in raw[:found.start()].decode("ascii", "replace").splitlines()[1:]:
        words = line.split()
        if not words:
            continue
        if words[0] == "format":
            fmt = words[1] if len(words) > 1 else None
        elif words[0] == "comment" and len(words) > 1 and words[1] == "harness":
            try:
                meta = json.loads(line.split("harness", 1)[1])
            except ValueError:
                meta = {}
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append(_Element(words[1], int(words[2])))
        elif words[0] == "property" and elements:
            elements[-1].properties.append(_ply_property(words, path))
    if fmt not in _PLY_ORDER:
        raise ValueError(f"{path}: PLY format {fmt!r} is not supported (ascii, binary_little_endian or "
                         f"binary_big_endian)")
    if any(e.count > MAX_PLY_POINTS for e in elements):
        raise ValueError(f"{path}: an element declares more than {MAX_PLY_POINTS} records")
    return fmt, meta, elements, found.end()


def _ply_property(words: list[str], path) -> tuple[str, Any]:
    """``property TYPE NAME`` or ``property list COUNT_TYPE ITEM_TYPE NAME``."""
    if len(words) == 3 and words[1] in _PLY_TYPES:
        return words[2], _PLY_TYPES[words[1]]
    if len(words) == 5 and words[1] == "list" and words[2] in _PLY_TYPES and words[3] in _PLY_TYPES:
        return words[4], (_PLY_TYPES[words[2]], _PLY_TYPES[words[3]])
    raise ValueError(f"{path}: property {' '.join(words[1:])!r} is not supported")


def _dtype(code: str, fmt: str) -> np.dtype:
    """A PLY scalar type in the file's byte order."""
    return np.dtype(code).newbyteorder(_PLY_ORDER[fmt])


def _skip_element(body: bytes, element: _Element, fmt: str, path) -> bytes:
    """The data after ``element``'s records (an element before the vertices: skipped unread)."""
    if fmt == "ascii":
        parts = body.split(b"\n", element.count)
        if len(parts) <= element.count and element.count:
            raise ValueError(f"{path}: truncated in element {element.name!r}")
        return parts[-1] if element.count else body
    if all(not isinstance(t, tuple) for _, t in element.properties):
        size = element.count * np.dtype([(n, _dtype(t, fmt)) for n, t in element.properties]).itemsize
    else:
        size = _uniform_list_size(body, element, fmt)
    if size is None:  # list properties of varying length: walk the records, each length read from its count
        size = 0
        for _ in range(element.count):
            for _, t in element.properties:
                if isinstance(t, tuple):
                    count_type, item_type = _dtype(t[0], fmt), _dtype(t[1], fmt)
                    if len(body) < size + count_type.itemsize:
                        raise ValueError(f"{path}: truncated in element {element.name!r}")
                    k = int(np.frombuffer(body, count_type, 1, size)[0])
                    size += count_type.itemsize + k * item_type.itemsize
                else:
                    size += _dtype(t, fmt).itemsize
    if len(body) < size:
        raise ValueError(f"{path}: truncated in element {element.name!r}")
    return body[size:]


def _uniform_list_size(body: bytes, element: _Element, fmt: str) -> int | None:
    """The bytes of ``element``'s records when its one list property has the same length in
    every record (a mesh's triangles: 3), checked at once on a strided view; None otherwise
    (several lists, lengths that vary, or too few bytes: the caller walks the records)."""
    lists = [i for i, (_, t) in enumerate(element.properties) if isinstance(t, tuple)]
    if len(lists) != 1 or element.count == 0:
        return None
    i = lists[0]
    count_type, item_type = (_dtype(t, fmt) for t in element.properties[i][1])
    before = sum(_dtype(t, fmt).itemsize for _, t in element.properties[:i])
    after = sum(_dtype(t, fmt).itemsize for _, t in element.properties[i + 1:])
    if len(body) < before + count_type.itemsize:
        return None
    k = int(np.frombuffer(body, count_type, 1, before)[0])
    record = before + count_type.itemsize + k * item_type.itemsize + after
    size = element.count * record
    if k < 0 or len(body) < size:
        return None
    counts = np.ndarray((element.count,), count_type, body, before, (record,))
    return size if bool((counts == k).all()) else None


def _ply_vertices(body: bytes, element: _Element, fmt: str, path) -> np.ndarray:
    """The vertex records as a structured array (native byte order)."""
    n, props = element.count, element.properties
    names = [name for name, _ in props]
    if any(isinstance(t, tuple) for _, t in props):
        raise ValueError(f"{path}: vertex list properties are not supported")
    if not {"x", "y", "z"} <= set(names):
        raise ValueError(f"{path}: {n} vertices with properties {names}; expected x, y, z")
    if n == 0:
        raise ValueError(f"{path}: has no points")
    if fmt != "ascii":
        dtype = np.dtype([(name, _dtype(t, fmt)) for name, t in props])
        if len(body) < n * dtype.itemsize:
            raise ValueError(f"{path}: truncated ({len(body)} bytes for {n} vertices of {dtype.itemsize})")
        data = np.frombuffer(body, dtype=dtype, count=n)
        native = all(data.dtype.fields[name][0].isnative for name in names)
        return data if native else data.astype([(name, data.dtype.fields[name][0].newbyteorder("=")) for name in names])
    rows = body.decode("ascii", "replace").split("\n")[:n]
    try:
        values = np.array([[float(w) for w in r.split()[:len(props)]] for r in rows], float)
    except ValueError:
        raise ValueError(f"{path}: unreadable ASCII vertex rows") from None
    if values.shape != (n, len(props)):
        raise ValueError(f"{path}: truncated ASCII vertex rows")
    data = np.zeros(n, np.dtype([(name, np.dtype(t)) for name, t in props]))
    for k, name in enumerate(names):
        data[name] = values[:, k]
    return data


def _ply_cloud(data: np.ndarray, meta: dict, path) -> DenseCloud:
    """The cloud of the vertices: colours where the file has them, each point's source where it
    is the harness's own."""
    n, names = len(data), set(data.dtype.names)
    xyz = np.stack([data[c].astype(float) for c in "xyz"], axis=1)
    rgb = (np.stack([data[c] for c in ("red", "green", "blue")], axis=1).astype(np.uint8)
           if {"red", "green", "blue"} <= names else np.zeros((n, 3), np.uint8))
    views = tuple(meta.get("views", ()))
    if {"view", "u", "v"} <= names and views:
        view = data["view"].astype(np.int32)
        pixel = np.stack([data["u"], data["v"]], axis=1).astype(np.float32)
        if view.min() < -1 or view.max() >= len(views):
            raise ValueError(f"{path}: a point's view is not one of the {len(views)} named")
    else:
        view, pixel = np.full(n, -1, np.int32), np.full((n, 2), np.nan, np.float32)
    size = meta.get("image_size", (0, 0))
    return DenseCloud(xyz, rgb, view, pixel, views, (int(size[0]), int(size[1])), backend=meta.get("backend", "file"))


def _harness_comment(meta, path) -> dict:
    """The ``comment harness {...}`` of a PLY, checked: ``views`` a list of image names,
    ``image_size`` two pixel counts, ``backend`` a name. ValueError naming the bad field (the
    comment is someone else's text)."""
    if not isinstance(meta, dict):
        return {}
    out = {}
    views = meta.get("views", [])
    if not isinstance(views, list) or not all(isinstance(v, str) for v in views):
        raise ValueError(f"{path}: its 'comment harness' views {str(views)[:60]!r} are not a list of image names")
    out["views"] = views
    size = meta.get("image_size", [0, 0])
    if not (isinstance(size, list) and len(size) == 2 and all(
            isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 1_000_000 for v in size)):
        raise ValueError(f"{path}: its 'comment harness' image_size {str(size)[:60]!r} is not [width, height] in pixels")
    out["image_size"] = size
    backend = meta.get("backend", "file")
    if not isinstance(backend, str):
        raise ValueError(f"{path}: its 'comment harness' backend {str(backend)[:60]!r} is not a name")
    out["backend"] = backend[:40]
    return out
