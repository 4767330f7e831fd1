"""Targets in 3D: each corner triangulated from its views, the scale bars' lengths measured
against the reconstruction, and their errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from harness.errors import ConfigError
from harness.metrics import mean_abs, scaled_percent_errors
from harness.targets.detect import capture_detections, detection_error_px
from harness.targets.markers import true_bar_lengths
from harness.targets.spec import MIN_PAIR_ANGLE_DEG, Targets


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


def corner_error_mm(points: dict[tuple[int, int], Triangulated], truth: dict[int, np.ndarray]) -> float:
    """RMS distance (mm) of triangulated corners from the true ones after the least-squares
    similarity between them (NaN with fewer than 3 corners)."""
    from harness.geometry import umeyama

    keys = [k for k, p in points.items() if np.all(np.isfinite(p.xyz)) and k[0] in truth]
    if len(keys) < 3:
        return math.nan
    src = np.array([points[k].xyz for k in keys])
    dst = np.array([truth[k[0]][k[1]] for k in keys])
    sim = umeyama(src, dst)
    return float(np.sqrt(np.mean(np.sum((sim.apply(src) - dst) ** 2, axis=1))))
