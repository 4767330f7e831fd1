"""Point clouds on disk: the harness's own PLY (each point with the view and pixel it came from)
and any other tool's vertices, read with every declared size checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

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
    tool's vertices with x, y, z (ASCII or binary little-endian; COLMAP's fused.ply, Meshroom's,
    Open3D's). Points without a recorded source have view -1. Raises ValueError on anything else;
    nothing in the file is executed or trusted beyond its declared sizes."""
    import json

    from harness.errors import ConfigError
    from harness.userfiles import read_bounded

    try:  # a FIFO or a device (/dev/zero) is refused before it is opened; the read is bounded
        raw = read_bounded(path, MAX_PLY_BYTES, "a PLY point cloud")
    except ConfigError as exc:
        raise ValueError(exc.problems[0]) from None
    end = raw.find(b"end_header\n")
    if not raw.startswith(b"ply\n") or end < 0 or end > 65536:
        raise ValueError(f"{path}: not a PLY file")
    lines = raw[:end].decode("ascii", "replace").splitlines()
    body = raw[end + len("end_header\n"):]
    fmt, meta, elements = None, {}, []
    for line in lines[1:]:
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
            elements.append([words[1], int(words[2]), []])
        elif words[0] == "property" and elements:
            if len(words) != 3 or words[1] not in _PLY_TYPES:
                raise ValueError(f"{path}: property {' '.join(words[1:])!r} is not supported (lists are not)")
            elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
    if fmt not in ("ascii", "binary_little_endian"):
        raise ValueError(f"{path}: PLY format {fmt!r} is not supported (ascii or binary_little_endian)")
    if not elements or elements[0][0] != "vertex":
        raise ValueError(f"{path}: no vertex element first")
    _, n, props = elements[0]
    names = [p[0] for p in props]
    if n > MAX_PLY_POINTS or not {"x", "y", "z"} <= set(names):
        raise ValueError(f"{path}: {n} vertices with properties {names}; expected x, y, z and at most "
                         f"{MAX_PLY_POINTS} points")
    if n == 0:
        raise ValueError(f"{path}: has no points")
    dtype = np.dtype(props)
    if fmt == "binary_little_endian":
        if len(body) < n * dtype.itemsize:
            raise ValueError(f"{path}: truncated ({len(body)} bytes for {n} vertices of {dtype.itemsize})")
        data = np.frombuffer(body, dtype=dtype, count=n)
    else:
        rows = body.decode("ascii", "replace").split("\n")[:n]
        try:
            values = np.array([[float(w) for w in r.split()[:len(props)]] for r in rows], float)
        except ValueError:
            raise ValueError(f"{path}: unreadable ASCII vertex rows") from None
        if values.shape != (n, len(props)):
            raise ValueError(f"{path}: truncated ASCII vertex rows")
        data = np.zeros(n, dtype)
        for k, name in enumerate(names):
            data[name] = values[:, k]
    xyz = np.stack([data[c].astype(float) for c in "xyz"], axis=1)
    rgb = (np.stack([data[c] for c in ("red", "green", "blue")], axis=1).astype(np.uint8)
           if {"red", "green", "blue"} <= set(names) else np.zeros((n, 3), np.uint8))
    meta = _harness_comment(meta, path)
    views = tuple(meta.get("views", ()))
    if "view" in names and views:
        view = data["view"].astype(np.int32)
        pixel = np.stack([data["u"], data["v"]], axis=1).astype(np.float32)
        if n and (view.min() < -1 or view.max() >= len(views)):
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
