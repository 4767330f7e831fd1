"""The exact reconstruction of a render: true cameras and poses, and the subject's and
turntable's points observed where the camera sees them.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from harness.geometry import Camera, camera_centre, project
from harness.render.folder import load_positions
from harness.subjects.base import Subject, TruthPoints

# --------------------------------------------------------------------------------------------
# Ground-truth reconstruction


def _turntable_points(r0: float, r1: float, rings: int = 4, per_ring: int = 144):
    """Rings of points on the turntable top between radii ``r0`` and ``r1``."""
    pts = []
    for k in range(rings):
        r = r0 + (r1 - r0) * (k + 0.5) / rings
        phi = 2 * math.pi * (np.arange(per_ring) + 0.5 * k) / per_ring
        pts.append(np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros(per_ring)], axis=1))
    return np.concatenate(pts)


def _write_exact_model(path: Path, X: np.ndarray, cam: Camera, views: list[dict], observed) -> None:
    """The exact reconstruction of points ``X``: true camera and poses, and each point observed
    at its projection in the views where ``observed(view, uv, depth)`` (indices into X) says so.
    Points seen in fewer than two views are left out."""
    import pycolmap

    rec = pycolmap.Reconstruction()
    model, params = cam.colmap()
    camera = pycolmap.Camera(model=model, width=cam.width, height=cam.height, params=params, camera_id=1)
    rec.add_camera_with_trivial_rig(camera)
    tracks: dict[int, list[tuple[int, int]]] = {}
    for image_id, view in enumerate(views, start=1):
        R, t = np.array(view["R"]), np.array(view["t"])
        uv, depth = project(cam, R, t, X)
        idx = observed(view, uv, depth)
        image = pycolmap.Image(name=view["name"], points2D=pycolmap.Point2DList(
            [pycolmap.Point2D(uv[k]) for k in idx]), camera_id=1, image_id=image_id)
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(pycolmap.Rotation3d(R), t))
        for p2d, k in enumerate(idx):
            tracks.setdefault(int(k), []).append((image_id, p2d))
    for k, elements in tracks.items():
        if len(elements) >= 2:
            rec.add_point3D(X[k], pycolmap.Track([pycolmap.TrackElement(i, j) for i, j in elements]))
    path.mkdir(parents=True, exist_ok=True)
    rec.write(str(path))


def _in_frame(cam: Camera, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
    return (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height) & (depth > 0)


def _pixels(cam: Camera, uv: np.ndarray) -> np.ndarray:
    return np.clip(uv.astype(int), 0, [cam.width - 1, cam.height - 1])


def truth_points(subject: Subject) -> TruthPoints:
    """The subject's ground-truth points and rings of points on the free turntable around it."""
    own = subject.truth_points()
    T = _turntable_points(subject.footprint_radius_mm(), subject.disc_radius_mm() * 0.95)
    normals = None
    if own.normals is not None:
        normals = np.concatenate([own.normals, np.tile([0.0, 0.0, 1.0], (len(T), 1))])
    return TruthPoints(np.concatenate([own.points, T]), own.parts + ("turntable",) * len(T), normals,
                       own.tolerance_mm)


def write_gt_model(path: Path, subject: Subject, cam: Camera, views: list[dict], folder: Path) -> None:
    """Write the exact reconstruction: true cameras, poses and the subject's and turntable's
    points with the observations the camera would make of them (in frame, on a pixel labelled
    with their part, and facing the camera or, without normals, where the pixel's rendered
    position is within the tolerance plus the pixel's footprint), so occluded points are left out."""
    truth = truth_points(subject)
    X = truth.points
    ids = subject.part_ids()
    parts = np.array([ids[p] for p in truth.parts])

    def observed(view, uv, depth):
        idx = np.nonzero(_in_frame(cam, uv, depth))[0]
        if truth.normals is not None:
            C = camera_centre(np.array(view["R"]), np.array(view["t"]))
            facing = np.einsum("ij,ij->i", truth.normals[idx], C - X[idx]) > 0
            idx = idx[facing]
        px = _pixels(cam, uv[idx])
        labels = cv2.imread(str(folder / "labels" / view["name"]), cv2.IMREAD_UNCHANGED)
        keep = labels[px[:, 1], px[:, 0]] == parts[idx]
        if truth.normals is None:
            seen = load_positions(folder, view["name"], cam)[px[:, 1], px[:, 0]]
            footprint = 2.0 * depth[idx] / cam.f  # mm per pixel at that depth, twice for margin
            keep &= np.linalg.norm(seen - X[idx], axis=1) <= truth.tolerance_mm + footprint
        return idx[keep]

    _write_exact_model(path, X, cam, views, observed)
