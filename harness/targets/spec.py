"""Coded targets and scale bars: the scale of any reconstruction from printed markers.

A *targets file* (YAML; shipped ones in ``scenes/targets/``) names an OpenCV ArUco / AprilTag
dictionary, the printed markers (id, side length in mm and, for a rendered scene, where each
sits), the scale bars (two markers and the distance between them, as measured with calipers)
and which bar is the reference::

    dictionary: DICT_APRILTAG_36h11
    markers:
      - {id: 0, size_mm: 12.0, on: turntable, at_mm: [45.0, 0.0]}
      - {id: 3, size_mm: 12.0, on: turntable, at_mm: [-45.0, 0.0], rotation_deg: 180}
    bars:
      - {name: a-b, from: 0, to: 3, length_mm: 90.00}
    reference: a-b

A marker's size is the side of its outer black square; it is printed with a white quiet zone
of one cell around it. ``on`` places it for rendering: ``turntable`` (``at_mm``: its centre
``[x, y]`` on the disc), a flat face of the subject by name (``at_mm``: ``[u, v]`` from the
face's centre along its axes) or ``pose`` (``at_mm``: ``[x, y, z]``, ``normal``: the way its
face looks). ``rotation_deg`` turns it in its plane. A bar joins the markers' centres, or a
corner of either (``from_corner``/``to_corner``: 0-3 in OpenCV's order, top-left first); in a
rendered scene its ``length_mm`` may be left out (it is then the exact distance).

The measurement (:func:`measure_targets`) uses no ground truth: markers are detected in every
registered image (OpenCV's ``ArucoDetector``, sub-pixel corner refinement), each corner is
triangulated from every registered view that sees it with the reconstruction's own cameras and
poses (the pair whose point most views agree with within a reprojection gate, then least
squares over those views), the model is scaled so the reference bar has its length, and each
other bar gets the paper's Eq. 6 ``%E = (known - measured) / known x 100``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from harness.errors import ConfigError
from harness.options import Spec

#: The dictionaries a targets file may name (OpenCV's predefined ones).
DICTIONARIES = ("DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000", "DICT_5X5_50", "DICT_5X5_100",
                "DICT_5X5_250", "DICT_5X5_1000", "DICT_6X6_50", "DICT_6X6_100", "DICT_6X6_250",
                "DICT_6X6_1000", "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250", "DICT_7X7_1000",
                "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9", "DICT_APRILTAG_36h10",
                "DICT_APRILTAG_36h11")
#: Markers float this far above the surface they are printed on (paper on a disc).
LIFT_MM = 0.02
#: A corner is triangulated only from view pairs whose rays meet at least at this angle.
MIN_PAIR_ANGLE_DEG = 1.0
MAX_MARKERS = 1000
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_+-]{0,39}")


@dataclass(frozen=True)
class Marker:
    id: int
    size_mm: float
    on: str | None = None
    at_mm: tuple[float, ...] | None = None
    rotation_deg: float = 0.0
    normal: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Bar:
    name: str
    start: int  # marker id ("from" in the file)
    end: int  # marker id ("to")
    length_mm: float | None = None
    start_corner: int | None = None
    end_corner: int | None = None


@dataclass(frozen=True)
class Targets:
    """A parsed, validated targets file."""

    dictionary: str
    markers: tuple[Marker, ...]
    bars: tuple[Bar, ...]
    reference: str

    def marker(self, marker_id: int) -> Marker:
        return next(m for m in self.markers if m.id == marker_id)

    def __json__(self) -> dict:
        """The file's own form (what :func:`parse_targets` reads back)."""
        markers = []
        for m in self.markers:
            d: dict[str, Any] = {"id": m.id, "size_mm": m.size_mm}
            if m.on is not None:
                d.update(on=m.on, at_mm=list(m.at_mm or ()))
            if m.rotation_deg:
                d["rotation_deg"] = m.rotation_deg
            if m.normal is not None:
                d["normal"] = list(m.normal)
            markers.append(d)
        bars = []
        for b in self.bars:
            d = {"name": b.name, "from": b.start, "to": b.end}
            if b.length_mm is not None:
                d["length_mm"] = b.length_mm
            if b.start_corner is not None:
                d["from_corner"] = b.start_corner
            if b.end_corner is not None:
                d["to_corner"] = b.end_corner
            bars.append(d)
        return {"dictionary": self.dictionary, "markers": markers, "bars": bars, "reference": self.reference}

    def placement(self) -> dict:
        """What a render depends on: the dictionary and the markers, not the calipers' numbers."""
        d = self.__json__()
        return {"dictionary": d["dictionary"], "markers": d["markers"]}


# --------------------------------------------------------------------------------------------
# Parsing


def _checked(problems: list[str], path: str, value: Any, spec: Spec) -> Any:
    """``value`` checked by ``spec`` (as every sweep option is), or None with the problem noted."""
    out, why = spec.coerce(value)
    if why:
        problems.append(f"{path}: {value!r} is not accepted; {why}")
        return None
    return out


#: Bounds that keep a targets file's numbers physical: a marker up to a metre wide, placed
#: within 10 m of the turntable's centre, a bar up to 100 m; angles in [-360, 360] degrees.
#: (1e300 passed ``targets check`` and failed later, in the sheet or mid-render.)
MAX_MARKER_MM = 1000.0
MAX_PLACEMENT_MM = 10_000.0
MAX_BAR_MM = 100_000.0
NUMBER = Spec(float, lo=-360.0, hi=360.0)
MARKER_SIZE = Spec(float, lo=0.0, lo_open=True, hi=MAX_MARKER_MM)
BAR_LENGTH = Spec(float, lo=0.0, lo_open=True, hi=MAX_BAR_MM)
DIRECTION = Spec(float, n=3, lo=-1e6, hi=1e6)
CORNER = Spec(int, lo=0, hi=3)


def _keys(problems, path, raw, allowed, required) -> bool:
    if not isinstance(raw, dict):
        problems.append(f"{path}: {str(raw)[:60]!r} is not accepted; expected a mapping")
        return False
    for key in raw:
        if key not in allowed:
            problems.append(f"{path}.{key}: unknown key {key!r}; accepted: {', '.join(allowed)}")
    for key in required:
        if key not in raw:
            problems.append(f"{path}.{key}: missing")
    return True


def dictionary_size(name: str) -> int:
    import cv2

    return len(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).bytesList)


def parse_targets(doc: Any, source: str = "<targets>") -> Targets:
    """Validate a targets document; ConfigError naming every problem by key path."""
    problems: list[str] = []
    if not _keys(problems, source, doc, ("dictionary", "markers", "bars", "reference"),
                 ("dictionary", "markers", "bars", "reference")):
        raise ConfigError(problems)
    dictionary = doc.get("dictionary")
    size = None
    if dictionary not in DICTIONARIES:
        problems.append(f"{source}: dictionary: {dictionary!r} is not accepted; accepted: {', '.join(DICTIONARIES)}")
    else:
        size = dictionary_size(dictionary)
    raw_markers = doc.get("markers")
    if not isinstance(raw_markers, list) or not raw_markers or len(raw_markers) > MAX_MARKERS:
        problems.append(f"{source}: markers: expected a list of 1 to {MAX_MARKERS} markers")
        raw_markers = []
    markers = [m for i, raw in enumerate(raw_markers)
               if (m := _marker(problems, f"{source}: markers[{i}]", raw, size)) is not None]
    ids = [m.id for m in markers]
    for mid in sorted({x for x in ids if ids.count(x) > 1}):
        problems.append(f"{source}: markers: id {mid} appears more than once")
    raw_bars = doc.get("bars")
    if not isinstance(raw_bars, list) or len(raw_bars) < 2:
        problems.append(f"{source}: bars: expected a list of at least two bars (the reference and one to measure)")
        raw_bars = raw_bars if isinstance(raw_bars, list) else []
    bars = [b for i, raw in enumerate(raw_bars) if (b := _bar(problems, f"{source}: bars[{i}]", raw, ids)) is not None]
    names = [b.name for b in bars]
    for name in sorted({x for x in names if names.count(x) > 1}):
        problems.append(f"{source}: bars: name {name!r} appears more than once")
    reference = doc.get("reference")
    if reference not in names:
        problems.append(f"{source}: reference: {reference!r} is not one of the bars ({', '.join(map(str, names))})")
    if problems:
        raise ConfigError(problems)
    return Targets(dictionary, tuple(markers), tuple(bars), reference)


def _marker(problems: list[str], path: str, m: Any, size: int | None) -> Marker | None:
    """One entry of ``markers:`` (its problems appended), or None when it cannot be one."""
    if isinstance(m, dict) and True in m and "on" not in m:  # YAML 1.1 reads a bare key on as true
        m = {("on" if k is True else k): v for k, v in m.items()}
    if not _keys(problems, path, m, ("id", "size_mm", "on", "at_mm", "rotation_deg", "normal"), ("id", "size_mm")):
        return None
    mid = _checked(problems, f"{path}.id", m.get("id"), Spec(int, lo=0, hi=(size or 10**6) - 1))
    side = _checked(problems, f"{path}.size_mm", m.get("size_mm"), MARKER_SIZE)
    rot = _checked(problems, f"{path}.rotation_deg", m.get("rotation_deg", 0.0), NUMBER)
    on, at, normal = m.get("on"), None, None
    if on is not None:
        if not isinstance(on, str) or not on:
            problems.append(f"{path}.on: {on!r} is not accepted; expected turntable, pose or a face's name")
            on = None
        else:
            at, normal = _placement(problems, path, m, on)
    elif "at_mm" in m or "normal" in m:
        problems.append(f"{path}.on: missing; at_mm places a marker on turntable, pose or a face")
    if mid is None or side is None or rot is None:
        return None
    return Marker(mid, side, on, at, rot, normal)


def _placement(problems: list[str], path: str, m: dict, on: str) -> tuple[Any, Any]:
    """A placed marker's ``at_mm`` (2 numbers on a surface, 3 at a pose) and, at a pose, its normal."""
    n = 3 if on == "pose" else 2
    at = normal = None
    if "at_mm" in m:
        at = _checked(problems, f"{path}.at_mm", m.get("at_mm"), Spec(float, n=n, lo=-MAX_PLACEMENT_MM, hi=MAX_PLACEMENT_MM))
    else:
        problems.append(f"{path}.at_mm: missing; a marker on {on} needs its position ({n} numbers)")
    if on == "pose":
        if "normal" in m:
            normal = _checked(problems, f"{path}.normal", m.get("normal"), DIRECTION)
        else:
            problems.append(f"{path}.normal: missing; a marker at a pose needs its normal")
        if normal is not None and np.linalg.norm(normal) < 1e-9:
            problems.append(f"{path}.normal: {list(normal)} has no direction")
            normal = None
    elif "normal" in m:
        problems.append(f"{path}.normal: only a marker on: pose has a normal")
    return at, normal


def _bar(problems: list[str], path: str, b: Any, ids: list[int]) -> Bar | None:
    """One entry of ``bars:`` between two of the markers ``ids``, or None when it cannot be one."""
    if not _keys(problems, path, b, ("name", "from", "to", "length_mm", "from_corner", "to_corner"),
                 ("name", "from", "to")):
        return None
    name = b.get("name")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        problems.append(f"{path}.name: {name!r} is not accepted; expected up to 40 letters, digits, _, + or -")
        return None
    ends = []
    for key in ("from", "to"):
        v = b.get(key)
        if v not in ids or isinstance(v, bool):
            problems.append(f"{path}.{key}: {v!r} is not one of the markers' ids ({', '.join(map(str, ids))})")
        ends.append(v)
    if ends[0] == ends[1] and ends[0] in ids and b.get("from_corner") == b.get("to_corner"):
        problems.append(f"{path}: joins marker {ends[0]} to itself")
    length = _checked(problems, f"{path}.length_mm", b["length_mm"], BAR_LENGTH) if "length_mm" in b else None
    corners = [_checked(problems, f"{path}.{k}", b[k], CORNER) if k in b else None for k in ("from_corner", "to_corner")]
    return Bar(name, ends[0], ends[1], length, corners[0], corners[1])


def load_targets(path: Path) -> Targets:
    """Read and validate a targets file (with every guard a sweep file gets)."""
    from harness.userfiles import read_yaml_file

    return parse_targets(read_yaml_file(Path(path), "a targets file"), str(path))
