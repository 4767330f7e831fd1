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

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .options import Spec
from .metrics import mean_abs, scaled_percent_errors

#: The dictionaries a targets file may name (OpenCV's predefined ones).
DICTIONARIES = ("DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000", "DICT_5X5_50", "DICT_5X5_100",
                "DICT_5X5_250", "DICT_5X5_1000", "DICT_6X6_50", "DICT_6X6_100", "DICT_6X6_250",
                "DICT_6X6_1000", "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250", "DICT_7X7_1000",
                "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9", "DICT_APRILTAG_36h10",
                "DICT_APRILTAG_36h11")
PLACES = ("turntable", "pose")  # or a face of the subject, by name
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

    @property
    def placed(self) -> bool:
        return all(m.on is not None for m in self.markers)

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
    markers: list[Marker] = []
    raw_markers = doc.get("markers")
    if not isinstance(raw_markers, list) or not raw_markers or len(raw_markers) > MAX_MARKERS:
        problems.append(f"{source}: markers: expected a list of 1 to {MAX_MARKERS} markers")
        raw_markers = []
    for i, m in enumerate(raw_markers):
        path = f"{source}: markers[{i}]"
        if isinstance(m, dict) and True in m and "on" not in m:  # YAML 1.1 reads a bare key on as true
            m = {("on" if k is True else k): v for k, v in m.items()}
        if not _keys(problems, path, m, ("id", "size_mm", "on", "at_mm", "rotation_deg", "normal"), ("id", "size_mm")):
            continue
        mid = _checked(problems, f"{path}.id", m.get("id"), Spec(int, lo=0, hi=(size or 10**6) - 1))
        side = _checked(problems, f"{path}.size_mm", m.get("size_mm"), MARKER_SIZE)
        rot = _checked(problems, f"{path}.rotation_deg", m.get("rotation_deg", 0.0), NUMBER)
        on, at, normal = m.get("on"), None, None
        if on is not None:
            if not isinstance(on, str) or not on:
                problems.append(f"{path}.on: {on!r} is not accepted; expected turntable, pose or a face's name")
                on = None
            else:
                n = 3 if on == "pose" else 2
                at = _checked(problems, f"{path}.at_mm", m.get("at_mm"), Spec(float, n=n, lo=-MAX_PLACEMENT_MM, hi=MAX_PLACEMENT_MM)) if "at_mm" in m else \
                    problems.append(f"{path}.at_mm: missing; a marker on {on} needs its position ({n} numbers)")
                if on == "pose":
                    normal = _checked(problems, f"{path}.normal", m.get("normal"), DIRECTION) if "normal" in m else \
                        problems.append(f"{path}.normal: missing; a marker at a pose needs its normal")
                    if normal is not None and np.linalg.norm(normal) < 1e-9:
                        problems.append(f"{path}.normal: {list(normal)} has no direction")
                        normal = None
                elif "normal" in m:
                    problems.append(f"{path}.normal: only a marker on: pose has a normal")
        elif "at_mm" in m or "normal" in m:
            problems.append(f"{path}.on: missing; at_mm places a marker on turntable, pose or a face")
        if mid is not None and side is not None and rot is not None:
            markers.append(Marker(mid, side, on, at, rot, normal))
    ids = [m.id for m in markers]
    for mid in sorted({x for x in ids if ids.count(x) > 1}):
        problems.append(f"{source}: markers: id {mid} appears more than once")
    bars: list[Bar] = []
    raw_bars = doc.get("bars")
    if not isinstance(raw_bars, list) or len(raw_bars) < 2:
        problems.append(f"{source}: bars: expected a list of at least two bars (the reference and one to measure)")
        raw_bars = raw_bars if isinstance(raw_bars, list) else []
    for i, b in enumerate(raw_bars):
        path = f"{source}: bars[{i}]"
        if not _keys(problems, path, b, ("name", "from", "to", "length_mm", "from_corner", "to_corner"),
                     ("name", "from", "to")):
            continue
        name = b.get("name")
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            problems.append(f"{path}.name: {name!r} is not accepted; expected up to 40 letters, digits, _, + or -")
            continue
        ends = []
        for key in ("from", "to"):
            v = b.get(key)
            if v not in ids or isinstance(v, bool):
                problems.append(f"{path}.{key}: {v!r} is not one of the markers' ids ({', '.join(map(str, ids))})")
            ends.append(v)
        if ends[0] == ends[1] and ends[0] in ids and b.get("from_corner") == b.get("to_corner"):
            problems.append(f"{path}: joins marker {ends[0]} to itself")
        length = _checked(problems, f"{path}.length_mm", b["length_mm"], BAR_LENGTH) if "length_mm" in b else None
        corners = [_checked(problems, f"{path}.{k}", b[k], CORNER) if k in b else None
                   for k in ("from_corner", "to_corner")]
        bars.append(Bar(name, ends[0], ends[1], length, corners[0], corners[1]))
    names = [b.name for b in bars]
    for name in sorted({x for x in names if names.count(x) > 1}):
        problems.append(f"{source}: bars: name {name!r} appears more than once")
    reference = doc.get("reference")
    if reference not in names:
        problems.append(f"{source}: reference: {reference!r} is not one of the bars ({', '.join(map(str, names))})")
    if problems:
        raise ConfigError(problems)
    return Targets(dictionary, tuple(markers), tuple(bars), reference)


def load_targets(path: Path) -> Targets:
    """Read and validate a targets file (with every guard a sweep file gets)."""
    from .config import read_yaml_file

    return parse_targets(read_yaml_file(Path(path), "a targets file"), str(path))


def disc_extent_mm(targets: Targets) -> float:
    """How far from the axis the printed squares (quiet zone included) of the markers on the
    turntable reach (0 with none)."""
    n = cells(targets.dictionary)
    return max((math.hypot(*m.at_mm) + quiet_side_mm(m, n) / math.sqrt(2) for m in targets.markers
                if m.on == "turntable"), default=0.0)


def check_for_rendering(targets: Targets, faces: dict, footprint_mm: float, where: str) -> list[str]:
    """Why ``targets`` cannot be rendered on a subject with these faces and this footprint (the
    disc widens to hold them)."""
    problems = []
    n_cells = cells(targets.dictionary)
    for i, m in enumerate(targets.markers):
        path = f"{where}: markers[{i}] (id {m.id})"
        if m.on is None:
            problems.append(f"{path}: has no on/at_mm; a rendered scene needs to know where each marker sits")
        elif m.on == "turntable":
            r = math.hypot(*m.at_mm)
            half = quiet_side_mm(m, n_cells) / math.sqrt(2)
            if r - half < footprint_mm:
                problems.append(f"{path}: at {r:.1f} mm from the axis its printed square reaches "
                                f"{r - half:.1f} mm, under the subject (which covers {footprint_mm:.1f} mm); "
                                f"move it out to at least {footprint_mm + half:.1f} mm")
        elif m.on != "pose" and m.on not in faces:
            problems.append(f"{path}: on: {m.on!r} is not accepted; accepted: turntable, pose"
                            + (f" or a face: {', '.join(faces)}" if faces else " (this subject has no flat faces)"))
        elif m.on in faces:
            face = faces[m.on]
            hu, hv = np.linalg.norm(face.u), np.linalg.norm(face.v)
            half = quiet_side_mm(m, n_cells) / 2 * (abs(math.cos(math.radians(m.rotation_deg)))
                                           + abs(math.sin(math.radians(m.rotation_deg))))
            if abs(m.at_mm[0]) + half > hu or abs(m.at_mm[1]) + half > hv:
                problems.append(f"{path}: does not fit on face {m.on} ({2 * hu:g} x {2 * hv:g} mm) at {list(m.at_mm)}")
    return problems


# --------------------------------------------------------------------------------------------
# Geometry of a printed marker


def cells(dictionary: str) -> int:
    """Cells along a marker's side, its one-cell black border included."""
    import cv2

    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)).markerSize + 2


def quiet_side_mm(marker: Marker, n_cells: int) -> float:
    """Side of the printed square with its white quiet zone (one cell each side)."""
    return marker.size_mm * (n_cells + 2) / n_cells


def marker_bitmap(dictionary: str, marker_id: int, px_per_cell: int) -> np.ndarray:
    """The marker with its one-cell white quiet zone, ``uint8`` black on white, row 0 on top."""
    import cv2

    n = cells(dictionary)
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    img = cv2.aruco.generateImageMarker(d, marker_id, n * px_per_cell, borderBits=1)
    return cv2.copyMakeBorder(img, px_per_cell, px_per_cell, px_per_cell, px_per_cell, cv2.BORDER_CONSTANT,
                              value=255)


def marker_frame(marker: Marker, faces: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(centre, right, up, normal)`` of a placed marker in the object frame (unit axes; the
    printed image's right and up as seen from the side its normal points to)."""
    c, s = math.cos(math.radians(marker.rotation_deg)), math.sin(math.radians(marker.rotation_deg))
    if marker.on == "turntable":
        origin = np.array([marker.at_mm[0], marker.at_mm[1], 0.0])
        u0, v0, n = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])
    elif marker.on == "pose":
        origin = np.array(marker.at_mm, float)
        n = np.array(marker.normal, float) / np.linalg.norm(marker.normal)
        up = np.array([0, 0, 1.0]) if abs(n[2]) < 0.9 else np.array([0, 1.0, 0])
        u0 = np.cross(up, n)
        u0 /= np.linalg.norm(u0)
        v0 = np.cross(n, u0)
    else:
        face = faces[marker.on]
        u0 = face.u / np.linalg.norm(face.u)
        v0 = face.v / np.linalg.norm(face.v)
        n = face.normal / np.linalg.norm(face.normal)
        origin = face.centre + marker.at_mm[0] * u0 + marker.at_mm[1] * v0
    u, v = c * u0 + s * v0, -s * u0 + c * v0
    return origin + LIFT_MM * n, u, v, n


def marker_corners(marker: Marker, faces: dict) -> np.ndarray:
    """The four outer corners ``(4, 3)`` in OpenCV's order: top-left, top-right, bottom-right,
    bottom-left of the printed image."""
    centre, u, v, _ = marker_frame(marker, faces)
    h = marker.size_mm / 2
    return np.array([centre + h * (-u + v), centre + h * (u + v), centre + h * (u - v), centre + h * (-u - v)])


def true_corners(targets: Targets, faces: dict) -> dict[int, np.ndarray]:
    return {m.id: marker_corners(m, faces) for m in targets.markers}


def true_bar_lengths(targets: Targets, corners: dict[int, np.ndarray]) -> dict[str, float]:
    """Each bar's exact length from true corner positions."""
    return {b.name: float(np.linalg.norm(_end(corners, b.start, b.start_corner) - _end(corners, b.end, b.end_corner)))
            for b in targets.bars}


def _end(corners: dict[int, np.ndarray], marker_id: int, corner: int | None) -> np.ndarray:
    c = corners[marker_id]
    return c.mean(axis=0) if corner is None else c[corner]


# --------------------------------------------------------------------------------------------
# Detection and triangulation


def detect_markers(image: np.ndarray, dictionary: str) -> dict[int, np.ndarray]:
    """Markers of ``dictionary`` in an 8-bit image: id -> corners ``(4, 2)`` in pixels (pixel
    centres at half-integers, as COLMAP's): OpenCV's detection and sub-pixel refinement, then
    the corners where lines fitted to the four edges meet (:func:`refine_corners`). An id
    seen twice is dropped."""
    import cv2

    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = 2
    params.cornerRefinementMaxIterations = 50
    params.cornerRefinementMinAccuracy = 0.01
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), params)
    corners, ids, _ = detector.detectMarkers(gray)
    out: dict[int, np.ndarray] = {}
    if ids is None:
        return out
    flat = [int(i) for i in ids.ravel()]
    n_cells = cells(dictionary)
    for c, i in zip(corners, flat):
        if flat.count(i) == 1:
            refined = refine_corners(gray, c.reshape(4, 2).astype(float), n_cells)
            out[i] = refined + 0.5  # OpenCV: pixel centres at integers
    return out


def refine_corners(gray: np.ndarray, corners: np.ndarray, n_cells: int) -> np.ndarray:
    """A marker's four outer corners from straight lines fitted to its four edges.

    Sub-pixel corner refinement of a square's corner (an L-junction, not a saddle) is pulled
    inwards on a foreshortened marker. Here every side is sampled across its middle 76 %: along
    the outward normal, within 0.45 of a cell (so only the black border and the white quiet
    zone are seen), the edge is where the intensity crosses half-way from the dark side to the
    bright; a total-least-squares line through those points is the side, and adjacent sides
    meet at the corners. ``corners`` are OpenCV's (pixel centres at integers, its order);
    returned unchanged when a side has too few clear edge points.
    """
    from scipy.ndimage import map_coordinates

    g = np.asarray(gray, np.float64)
    c = np.asarray(corners, float)
    side = float(np.mean(np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)))
    reach = max(1.5, 0.45 * side / n_cells)
    offsets = np.arange(-reach, reach + 1e-9, 0.25)
    quarter = max(1, len(offsets) // 4)
    lines = []
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        length = float(np.linalg.norm(b - a))
        if length < 4:
            return c
        d = (b - a) / length
        normal = np.array([-d[1], d[0]])
        if normal @ ((a + b) / 2 - c.mean(axis=0)) < 0:
            normal = -normal  # outwards: from the black border to the white quiet zone
        t = np.linspace(0.12, 0.88, max(8, int(length)))
        base = a[None] + t[:, None] * (b - a)[None]  # (T, 2)
        q = base[:, None, :] + offsets[None, :, None] * normal[None, None, :]  # (T, O, 2)
        prof = map_coordinates(g, [q[..., 1].ravel(), q[..., 0].ravel()], order=1, mode="nearest").reshape(q.shape[:2])
        dark, bright = prof[:, :quarter].mean(axis=1), prof[:, -quarter:].mean(axis=1)
        mid = (dark + bright) / 2
        points = []
        for j in np.nonzero(bright - dark > 20)[0]:
            above = np.nonzero(prof[j] > mid[j])[0]
            if len(above) == 0 or above[0] == 0:
                continue
            i = above[0]
            f = (mid[j] - prof[j, i - 1]) / (prof[j, i] - prof[j, i - 1])
            points.append(base[j] + (offsets[i - 1] + f * 0.25) * normal)
        if len(points) < 4:
            return c
        points = np.array(points)
        centre = points.mean(axis=0)
        direction = np.linalg.svd(points - centre)[2][0]
        lines.append((centre, direction))
    out = []
    for k in range(4):  # corner k joins side k-1 (into it) and side k (out of it)
        (p1, d1), (p2, d2) = lines[k - 1], lines[k]
        try:
            s = np.linalg.solve(np.array([d1, -d2]).T, p2 - p1)
        except np.linalg.LinAlgError:
            return c
        out.append(p1 + s[0] * d1)
    out = np.array(out)
    return out if np.all(np.isfinite(out)) and np.abs(out - c).max() < max(2.0, 0.5 * side / n_cells) else c


@dataclass(frozen=True)
class View:
    """One registered image for triangulation: its camera (pycolmap-like: ``cam_from_img``,
    ``img_from_cam``) and pose ``x_cam = R x + t``."""

    name: str
    camera: Any
    R: np.ndarray
    t: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        return -self.R.T @ self.t


@dataclass(frozen=True)
class Triangulated:
    xyz: np.ndarray  # (3,), NaN when not triangulated
    views: tuple[str, ...]  # the views it rests on
    rms_px: float
    reason: str = ""


def _reprojection(views: list[View], uv: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixel distance of ``X``'s projection from ``uv`` in each view (inf behind a camera); the
    views sharing a camera are projected in one call."""
    R = np.array([v.R for v in views])
    t = np.array([v.t for v in views])
    xc = np.einsum("nij,j->ni", R, X) + t
    err = np.full(len(views), np.inf)
    front = xc[:, 2] > 0
    groups: dict = {}
    for i, v in enumerate(views):
        if front[i]:
            groups.setdefault(getattr(v.camera, "camera_id", id(v.camera)), []).append(i)
    for idx in groups.values():
        proj = np.asarray(views[idx[0]].camera.img_from_cam(xc[idx]))
        err[idx] = np.linalg.norm(proj - uv[idx], axis=1)
    return err


def _dlt(views: list[View], xy: np.ndarray) -> np.ndarray:
    rows = []
    for v, (x, y) in zip(views, xy):
        P = np.hstack([v.R, v.t[:, None]])
        rows += [x * P[2] - P[0], y * P[2] - P[1]]
    _, _, vt = np.linalg.svd(np.array(rows))
    h = vt[-1]
    return h[:3] / h[3] if abs(h[3]) > 1e-15 else np.full(3, np.nan)


def triangulate(views: list[View], uv: np.ndarray, gate_px: float = 2.0) -> Triangulated:
    """A point seen at pixels ``uv (N, 2)`` in ``views``: COLMAP's robust multi-view
    triangulation (``pycolmap.estimate_triangulation``: LO-RANSAC on the reprojection error,
    ``gate_px``, views at least :data:`MIN_PAIR_ANGLE_DEG` apart, a fixed seed), refined by
    least squares on the reprojection errors of the views it kept, whose set is then settled
    once more. (It replaced a search over every two-view DLT, quadratic in the views:
    ``benchmarks/triangulation.py`` measures both.)"""
    import pycolmap
    from scipy.optimize import least_squares

    n = len(views)
    if n < 2:
        return Triangulated(np.full(3, np.nan), (), math.nan, f"seen in {n} registered view{'s' * (n != 1)}")
    uv = np.asarray(uv, float)
    options = pycolmap.EstimateTriangulationOptions()
    options.residual_type = pycolmap.TriangulationResidualType.REPROJECTION_ERROR
    options.ransac.max_error = gate_px
    options.ransac.random_seed = 0  # LO-RANSAC draws: seeded, so a corner is the same on every run
    options.ransac.num_threads = 1
    options.min_tri_angle = math.radians(MIN_PAIR_ANGLE_DEG)
    found = pycolmap.estimate_triangulation(uv, [pycolmap.Rigid3d(pycolmap.Rotation3d(v.R), v.t) for v in views],
                                            [v.camera for v in views], options)
    if found is None or not np.all(np.isfinite(found["xyz"])):
        xy = np.array([np.asarray(v.camera.cam_from_img(uv[i][None]))[0] for i, v in enumerate(views)])
        rays = np.array([v.R.T @ np.append(p, 1.0) for v, p in zip(views, xy)])
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        widest = math.degrees(math.acos(min(1.0, float(np.min(np.abs(rays @ rays.T))))))
        if widest < MIN_PAIR_ANGLE_DEG:
            return Triangulated(np.full(3, np.nan), (), math.nan,
                                f"its {n} views are less than {MIN_PAIR_ANGLE_DEG:g} degrees apart")
        return Triangulated(np.full(3, np.nan), (), math.nan, f"no two of its {n} views agree within {gate_px:g} px")
    best = np.asarray(found["xyz"], float)
    inliers = _reprojection(views, uv, best) < gate_px
    X = best
    for _ in range(2):
        if inliers.sum() < 2:
            break
        sel = [views[k] for k in np.nonzero(inliers)[0]]
        target = uv[inliers]

        def residual(p, sel=sel, target=target):
            out = []
            for v, q in zip(sel, target):
                xc = v.R @ p + v.t
                out.append(np.asarray(v.camera.img_from_cam(xc[None]))[0] - q if xc[2] > 1e-12 else [1e6, 1e6])
            return np.concatenate(out)

        X = least_squares(residual, X, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12).x
        inliers = _reprojection(views, uv, X) < gate_px
    if inliers.sum() < 2:
        return Triangulated(np.full(3, np.nan), (), math.nan,
                            f"no two of its {n} views agree within {gate_px:g} px")
    err = _reprojection(views, uv, X)[inliers]
    return Triangulated(X, tuple(views[k].name for k in np.nonzero(inliers)[0]),
                        float(np.sqrt(np.mean(err ** 2))))


def bar_lengths(targets: Targets, points: dict[tuple[int, int], Triangulated]) -> tuple[dict, dict]:
    """Each bar's length in the model's units from triangulated corners ``(marker id, corner)``;
    NaN with a reason where a corner it needs was not triangulated."""
    lengths, reasons = {}, {}
    for b in targets.bars:
        ends, why = [], []
        for mid, corner in ((b.start, b.start_corner), (b.end, b.end_corner)):
            ks = range(4) if corner is None else [corner]
            missing = [k for k in ks if (mid, k) not in points or not np.all(np.isfinite(points[(mid, k)].xyz))]
            if missing:
                reason = next((points[(mid, k)].reason for k in missing if (mid, k) in points), "never detected")
                why.append(f"marker {mid} corner {missing[0]}: {reason}")
                continue
            ends.append(np.mean([points[(mid, k)].xyz for k in ks], axis=0))
        if why:
            lengths[b.name], reasons[b.name] = math.nan, "; ".join(why)
        else:
            lengths[b.name] = float(np.linalg.norm(ends[0] - ends[1]))
    return lengths, reasons


def bar_columns(targets: Targets, measured: dict[str, float], known: dict[str, float],
                reasons: dict[str, str]) -> dict:
    """The table's scale-bar columns: each bar's length scaled to the reference bar, its Eq. 6
    %E (none for the reference) and the mean |%E| of the others."""
    ref = measured.get(targets.reference, math.nan)
    scale = known[targets.reference] / ref if ref and math.isfinite(ref) else math.nan
    errors = scaled_percent_errors(measured, known, targets.reference)
    row: dict = {}
    for b in targets.bars:
        row[f"bar_{b.name}_mm"] = scale * measured[b.name] if math.isfinite(scale) else math.nan
        if b.name != targets.reference:
            row[f"bar_{b.name}_pct_error"] = errors[b.name]
    row["bars_mean_abs_pct_error"] = mean_abs(errors.values())
    row["bars_reference"] = targets.reference
    notes = [f"bar {n}: {r}" for n, r in reasons.items()]
    if not math.isfinite(scale):
        notes.append(f"reference bar {targets.reference} unmeasurable")
    row["bars_notes"] = "; ".join(notes)
    return row


def known_bar_lengths(targets: Targets, truth: dict[str, float] | None = None) -> dict[str, float]:
    """Each bar's known length: the calipers' number where given, else the exact one."""
    out = {}
    for b in targets.bars:
        if b.length_mm is not None:
            out[b.name] = b.length_mm
        elif truth is not None:
            out[b.name] = truth[b.name]
        else:
            raise ConfigError([f"bar {b.name}: no length_mm, and these are not rendered targets"])
    return out


def registered_views(rec) -> list[View]:
    views = []
    for im in rec.images.values():
        if not im.has_pose:
            continue
        pose = im.cam_from_world()
        views.append(View(im.name, rec.cameras[im.camera_id], np.asarray(pose.rotation.matrix()),
                          np.asarray(pose.translation)))
    return sorted(views, key=lambda v: v.name)


def detections(image_dir: Path, names: list[str], dictionary: str) -> dict[str, tuple[dict, tuple[int, int]]]:
    """Each named image's detected markers and its size ``(width, height)``."""
    import cv2

    out = {}
    for name in names:
        img = cv2.imread(str(Path(image_dir) / name), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError(f"{Path(image_dir) / name}: cannot read the image to detect targets in")
        out[name] = (detect_markers(img, dictionary), (img.shape[1], img.shape[0]))
    return out


#: A capture's markers, detected once when it is made (every cell of the capture reads them).
DETECTIONS_FILE = "targets_detected.json"
#: Bump with any change to :func:`detect_markers`: older files are then detected again.
DETECTOR = 2


def detect_capture(folder: Path, dictionary: str) -> None:
    """Detect the markers of every image of a capture folder into its DETECTIONS_FILE (written
    before the folder's manifest, so its checksum guards it)."""
    import json

    from .layout import atomic_write_text

    names = sorted(p.name for p in (Path(folder) / "images").glob("*.png"))
    found = detections(Path(folder) / "images", names, dictionary)
    atomic_write_text(Path(folder) / DETECTIONS_FILE, json.dumps({
        "detector": DETECTOR, "dictionary": dictionary,
        "images": {n: {"size": list(size), "markers": {str(i): c.tolist() for i, c in marks.items()}}
                   for n, (marks, size) in found.items()}}))


def capture_detections(image_dir: Path, names: list[str], dictionary: str) -> dict[str, tuple[dict, tuple[int, int]]]:
    """The detections of ``names``: from their capture's DETECTIONS_FILE when it holds them for
    this detector and dictionary, else detected now (a capture made before it existed)."""
    import json

    try:
        data = json.loads((Path(image_dir).parent / DETECTIONS_FILE).read_text())
        if data["detector"] == DETECTOR and data["dictionary"] == dictionary:
            images = data["images"]
            return {n: ({int(i): np.array(c, float).reshape(4, 2) for i, c in images[n]["markers"].items()},
                        tuple(int(x) for x in images[n]["size"])) for n in names}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    return detections(image_dir, names, dictionary)


def triangulate_corners(views: list[View], found: dict[str, tuple[dict, tuple[int, int]]],
                        targets: Targets, gate_px: float) -> dict[tuple[int, int], Triangulated]:
    """Every corner of every marker from the views it was detected in (pixels scaled to each
    view's camera, so a model of downsampled images is measured on full-size detections)."""
    points = {}
    for m in targets.markers:
        for k in range(4):
            sel, uv = [], []
            for v in views:
                marks, (w, h) = found.get(v.name, ({}, (0, 0)))
                if m.id in marks:
                    sel.append(v)
                    uv.append(marks[m.id][k] * np.array([v.camera.width / w, v.camera.height / h]))
            points[(m.id, k)] = triangulate(sel, np.array(uv).reshape(-1, 2), gate_px)
    return points


def measure_targets(rec, image_dir: Path, targets: Targets, gate_px: float = 2.0,
                    truth_corners: dict[int, np.ndarray] | None = None, truth_project=None) -> tuple[dict, dict]:
    """The scale bars of a pycolmap Reconstruction whose images are in ``image_dir``: table
    columns and a per-corner detail (views and reprojection error behind each corner).

    ``truth_corners`` (a rendered scene's exact corners) adds ``targets_corner_error_mm``: the
    RMS distance of the triangulated corners from the truth after a similarity alignment; with
    ``truth_project(name, X) -> pixels`` (the true cameras) also ``targets_detection_error_px``,
    the RMS distance of the detected corners from where the true camera sees them.
    """
    views = registered_views(rec)
    found = capture_detections(image_dir, [v.name for v in views], targets.dictionary)
    points = triangulate_corners(views, found, targets, gate_px)
    measured, reasons = bar_lengths(targets, points)
    true_lengths = true_bar_lengths(targets, truth_corners) if truth_corners else None
    known = known_bar_lengths(targets, true_lengths)
    row = bar_columns(targets, measured, known, reasons)
    ok = [p for p in points.values() if np.all(np.isfinite(p.xyz))]
    row["targets_markers_detected"] = len({mid for marks, _ in found.values() for mid in marks})
    row["targets_corners_triangulated"] = len(ok)
    row["targets_corner_views"] = float(np.mean([len(p.views) for p in ok])) if ok else math.nan
    row["targets_reprojection_px"] = float(np.sqrt(np.mean([p.rms_px ** 2 for p in ok]))) if ok else math.nan
    if truth_corners is not None:
        row["targets_corner_error_mm"] = corner_error_mm(points, truth_corners)
        if truth_project is not None:
            row["targets_detection_error_px"] = detection_error_px(found, truth_corners, truth_project)
    ref = measured.get(targets.reference, math.nan)
    scale = known[targets.reference] / ref if ref and math.isfinite(ref) else math.nan
    detail = {"dictionary": targets.dictionary, "gate_px": gate_px, "known_mm": known,
              "scale_mm_per_unit": scale if math.isfinite(scale) else None,
              "corners": [{"marker": mid, "corner": k, "xyz": [float(x) for x in p.xyz] if np.all(np.isfinite(p.xyz))
                           else None, "views": list(p.views), "rms_px": p.rms_px if math.isfinite(p.rms_px) else None,
                           "reason": p.reason} for (mid, k), p in sorted(points.items())],
              "detections": {name: {str(mid): c.tolist() for mid, c in marks.items()}
                             for name, (marks, _) in sorted(found.items())}}
    return row, detail


def detection_error_px(found: dict[str, tuple[dict, tuple[int, int]]], truth: dict[int, np.ndarray],
                       truth_project) -> float:
    """RMS pixel distance of every detected corner from its true projection."""
    d2 = []
    for name, (marks, _) in found.items():
        for mid, uv in marks.items():
            if mid in truth:
                d2.extend(np.sum((np.asarray(truth_project(name, truth[mid])) - uv) ** 2, axis=1))
    return float(np.sqrt(np.mean(d2))) if d2 else math.nan


def corner_error_mm(points: dict[tuple[int, int], Triangulated], truth: dict[int, np.ndarray]) -> float:
    """RMS distance (mm) of triangulated corners from the true ones after the least-squares
    similarity between them (NaN with fewer than 3 corners)."""
    from .geometry import umeyama

    keys = [k for k, p in points.items() if np.all(np.isfinite(p.xyz)) and k[0] in truth]
    if len(keys) < 3:
        return math.nan
    src = np.array([points[k].xyz for k in keys])
    dst = np.array([truth[k[0]][k[1]] for k in keys])
    sim = umeyama(src, dst)
    return float(np.sqrt(np.mean(np.sum((sim.apply(src) - dst) ** 2, axis=1))))
