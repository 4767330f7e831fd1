"""The printed markers' geometry: their bitmaps, corners and sizes on the disc and the subject.
"""

from __future__ import annotations

import math

import numpy as np

from harness.targets.spec import LIFT_MM, Marker, Targets


def disc_extent_mm(targets: Targets) -> float:
    """How far from the axis the printed squares (quiet zone included) of the markers on the
    turntable reach (0 with none)."""
    n = cells(targets.dictionary)
    return max((math.hypot(*m.at_mm) + quiet_side_mm(m, n) / math.sqrt(2) for m in targets.markers
                if m.on == "turntable"), default=0.0)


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
