"""Finding the coded targets in images: ArUco detection, sub-pixel corners, a capture's detections.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from harness.store.keys import TARGET_DETECTOR_VERSION
from harness.store.layout import images_dir
from harness.targets.markers import cells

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


def detect_capture(folder: Path, dictionary: str) -> None:
    """Detect the markers of every image of a capture folder into its DETECTIONS_FILE (written
    before the folder's manifest, so its checksum guards it)."""
    import json

    from harness.store.layout import atomic_write_text

    names = sorted(p.name for p in images_dir(folder).glob("*.png"))
    found = detections(images_dir(folder), names, dictionary)
    atomic_write_text(Path(folder) / DETECTIONS_FILE, json.dumps({
        "detector": TARGET_DETECTOR_VERSION, "dictionary": dictionary,
        "images": {n: {"size": list(size), "markers": {str(i): c.tolist() for i, c in marks.items()}}
                   for n, (marks, size) in found.items()}}))


def capture_detections(image_dir: Path, names: list[str], dictionary: str) -> dict[str, tuple[dict, tuple[int, int]]]:
    """The detections of ``names``: from their capture's DETECTIONS_FILE when it holds them for
    this detector and dictionary, else detected now (a capture made before it existed)."""
    import json

    try:
        data = json.loads((Path(image_dir).parent / DETECTIONS_FILE).read_text())
        if data["detector"] == TARGET_DETECTOR_VERSION and data["dictionary"] == dictionary:
            images = data["images"]
            return {n: ({int(i): np.array(c, float).reshape(4, 2) for i, c in images[n]["markers"].items()},
                        tuple(int(x) for x in images[n]["size"])) for n in names}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    return detections(image_dir, names, dictionary)


def detection_error_px(found: dict[str, tuple[dict, tuple[int, int]]], truth: dict[int, np.ndarray],
                       truth_project) -> float:
    """RMS pixel distance of every detected corner from its true projection."""
    d2 = []
    for name, (marks, _) in found.items():
        for mid, uv in marks.items():
            if mid in truth:
                d2.extend(np.sum((np.asarray(truth_project(name, truth[mid])) - uv) ** 2, axis=1))
    return float(np.sqrt(np.mean(d2))) if d2 else math.nan
