"""Accuracy against calibrated cameras and a scan: the similarity that aligns a reconstruction,
pose errors and their AUC, baselines, and the cloud's accuracy and completeness.
"""

from __future__ import annotations

import math
import os

import numpy as np

from harness.geometry import Similarity, trimmed_similarity, umeyama
from harness.machine import redirect_native_stderr
from harness.truth.cameras import TruthCameras, truth_reconstruction

#: The relative-pose AUC thresholds, degrees (the Image Matching Challenge's).
AUC_THRESHOLDS_DEG = (1.0, 2.0, 5.0)
#: Camera pairs at least this far apart around the object's centre give the baselines.
BASELINE_MIN_ANGLE_DEG = 90.0
ALIGNMENTS = ("least_squares", "robust")


# --------------------------------------------------------------------------------------------
# Metrics: pure functions


def align_centres(est: np.ndarray, true: np.ndarray, method: str = "least_squares") -> tuple[Similarity, np.ndarray]:
    """The similarity ``true ~ s R est + t`` of estimated to true camera centres ``(n, 3)``, and
    the cameras it was fitted on (all, for least squares). ValueError for fewer than 3 cameras
    or centres in a line (no rotation is defined)."""
    est, true = np.asarray(est, float), np.asarray(true, float)
    if len(est) < 3:
        raise ValueError(f"{len(est)} cameras; a similarity needs at least 3")
    spread = np.linalg.svd(est - est.mean(0), compute_uv=False)
    if spread[1] <= 1e-9 * max(spread[0], 1e-300):
        raise ValueError("the camera centres are in a line; no rotation about it is defined")
    if method == "robust":
        return trimmed_similarity(est, true)
    if method != "least_squares":
        raise ValueError(f"alignment {method!r}: expected one of {', '.join(ALIGNMENTS)}")
    # Umeyama's closed form, as pycolmap.estimate_sim3d, which returns nothing for coplanar
    # centres: a turntable ring's are (the determinant's sign fixes the rotation there).
    return umeyama(est, true), np.ones(len(est), bool)


def _angle_deg(R: np.ndarray) -> np.ndarray:
    """Rotation angles of ``(n, 3, 3)`` matrices, degrees: ``atan2(sin, cos)`` from the skew part
    and the trace, exact near 0 where ``arccos`` of the trace loses half the digits."""
    R = np.asarray(R, float)
    v = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    return np.degrees(np.arctan2(np.linalg.norm(v, axis=1) / 2.0, (np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0))


def pose_errors(R_est: np.ndarray, C_est: np.ndarray, R_true: np.ndarray, C_true: np.ndarray,
                sim: Similarity) -> tuple[np.ndarray, np.ndarray]:
    """Per camera: the rotation error in degrees and the centre error (truth units) of the
    estimated poses moved into the truth's frame by ``sim`` (``X_true = s R X_est + t``): a
    camera's ``cam_from_world`` rotation becomes ``R_est R^T``, its centre ``s R C + t``."""
    R_est, R_true = np.asarray(R_est, float), np.asarray(R_true, float)
    moved = np.einsum("nij,kj->nik", R_est, sim.R)  # R_est @ sim.R.T
    rot = _angle_deg(np.einsum("nji,njk->nik", moved, R_true))  # moved^T R_true
    centres = sim.apply(np.asarray(C_est, float))
    return rot, np.linalg.norm(centres - np.asarray(C_true, float), axis=1)


def relative_pose_errors(R_est, t_est, R_true, t_true) -> np.ndarray:
    """For every pair ``i < j`` of cameras, the larger of the relative rotation error and the
    angle between the relative translations (degrees), as the Image Matching Challenge scores
    a pair: ``R_ij = R_j R_i^T``, ``t_ij = t_j - R_ij t_i``. A zero translation (the two
    cameras at one place) has an undefined direction and scores 180 degrees."""
    R_est, t_est = np.asarray(R_est, float), np.asarray(t_est, float)
    R_true, t_true = np.asarray(R_true, float), np.asarray(t_true, float)
    out = []
    n = len(R_est)
    for i in range(n):
        for j in range(i + 1, n):
            Re, Rg = R_est[j] @ R_est[i].T, R_true[j] @ R_true[i].T
            te, tg = t_est[j] - Re @ t_est[i], t_true[j] - Rg @ t_true[i]
            rot = float(_angle_deg((Re.T @ Rg)[None])[0])
            ne, ng = np.linalg.norm(te), np.linalg.norm(tg)
            trans = 180.0 if ne == 0 or ng == 0 else math.degrees(
                math.atan2(np.linalg.norm(np.cross(te, tg)), float(te @ tg)))
            out.append(max(rot, trans))
    return np.asarray(out, float)


def pose_auc(errors, thresholds=AUC_THRESHOLDS_DEG) -> list[float]:
    """Area under the recall curve of ``errors`` up to each threshold, over the threshold
    (0 to 1): the fraction of pairs within an error, integrated from 0 to the threshold
    (SuperGlue's and the Image Matching Challenge's ``pose_auc``). NaN without errors."""
    errors = np.sort(np.asarray(errors, float))
    if not len(errors):
        return [math.nan for _ in thresholds]
    recall = np.arange(1, len(errors) + 1) / len(errors)
    e, r = np.r_[0.0, errors], np.r_[0.0, recall]
    out = []
    for t in thresholds:
        last = int(np.searchsorted(e, t))
        x, y = np.r_[e[:last], t], np.r_[r[:last], r[last - 1]]
        out.append(float(np.sum((x[1:] - x[:-1]) * (y[1:] + y[:-1]) / 2.0) / t))
    return out


def ring_centre(R: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The point nearest every camera's optical axis (least squares): where a ring of cameras
    looks, the object's centre. ValueError when the axes are all parallel."""
    A, b = np.zeros((3, 3)), np.zeros(3)
    for Ri, Ci in zip(np.asarray(R, float), np.asarray(C, float)):
        d = Ri[2]  # the optical axis in world coordinates: R^T [0, 0, 1]
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ Ci
    if np.linalg.matrix_rank(A) < 3:
        raise ValueError("the cameras' optical axes are parallel; they look at no one point")
    return np.linalg.solve(A, b)


def baseline_pairs(C: np.ndarray, centre: np.ndarray, min_angle_deg: float = BASELINE_MIN_ANGLE_DEG) -> list[tuple[int, int]]:
    """Pairs ``(i, j)``, ``i < j``, of cameras at least ``min_angle_deg`` apart as seen from
    ``centre``."""
    v = np.asarray(C, float) - np.asarray(centre, float)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    cos = np.cos(math.radians(min_angle_deg))
    return [(i, j) for i in range(len(v)) for j in range(i + 1, len(v)) if v[i] @ v[j] <= cos + 1e-12]


def baseline_pct_errors(C_est: np.ndarray, C_true: np.ndarray, pairs, scale: float) -> np.ndarray:
    """Eq. 6, ``(known - measured) / known x 100``, of each pair's distance: known between the
    true centres, measured between the estimated ones times ``scale`` (the alignment's)."""
    C_est, C_true = np.asarray(C_est, float), np.asarray(C_true, float)
    out = []
    for i, j in pairs:
        known = np.linalg.norm(C_true[i] - C_true[j])
        measured = scale * np.linalg.norm(C_est[i] - C_est[j])
        out.append((known - measured) / known * 100.0)
    return np.asarray(out, float)


#: Completeness is reported at these distances, mm (DTU's and ETH3D's scale for small objects).
COMPLETENESS_TAUS_MM = (1.0, 2.0, 5.0)


def nearest_distances(points: np.ndarray, to: np.ndarray) -> np.ndarray:
    """For each of ``points (n, 3)``, the distance to the nearest of ``to (m, 3)``."""
    from scipy.spatial import cKDTree

    points, to = np.asarray(points, float).reshape(-1, 3), np.asarray(to, float).reshape(-1, 3)
    if not len(points) or not len(to):
        return np.full(len(points), np.inf)
    return cKDTree(to).query(points, k=1)[0]


def cloud_accuracy(points: np.ndarray, scan: np.ndarray) -> float:
    """Median distance from the reconstructed ``points`` to the reference ``scan`` (both in one
    frame and unit): the benchmarks' accuracy. A scan's spacing adds up to half of itself (the
    nearest scan point, not the surface); NaN without points."""
    d = nearest_distances(points, scan)
    return float(np.median(d)) if len(d) else math.nan


def cloud_completeness(points: np.ndarray, scan: np.ndarray, tau: float) -> float:
    """Percent of the ``scan``'s points with a reconstructed point within ``tau``: the
    benchmarks' completeness."""
    d = nearest_distances(scan, points)
    return float(100.0 * np.mean(d <= tau)) if len(d) else math.nan


#: Reconstructed points farther outside the scan's bounding box than this share of its diagonal
#: are the background (a turntable, a table) that a scan of the specimen does not cover; they are
#: left out of the accuracy, as the benchmarks crop to the region they observed.
SCAN_MARGIN = 0.05


def crop_to_scan(points: np.ndarray, scan: np.ndarray, margin: float = SCAN_MARGIN) -> np.ndarray:
    """The ``points`` inside the ``scan``'s bounding box grown by ``margin`` of its diagonal."""
    points, scan = np.asarray(points, float).reshape(-1, 3), np.asarray(scan, float).reshape(-1, 3)
    lo, hi = scan.min(0), scan.max(0)
    grow = margin * float(np.linalg.norm(hi - lo))
    inside = np.all((points >= lo - grow) & (points <= hi + grow), axis=1)
    return points[inside]


def measure_cloud(points: np.ndarray, sim: Similarity, scan: np.ndarray, mm_per_unit: float, prefix: str = "cloud") -> dict:
    """Accuracy and completeness (mm) of model-frame ``points`` moved into the truth's frame by
    the cameras' alignment ``sim``, against ``scan`` (truth units), on the points within the
    scan's region (:func:`crop_to_scan`; ``<prefix>_points`` counts them, of ``_points_all``)."""
    everything = sim.apply(np.asarray(points, float).reshape(-1, 3)) * mm_per_unit
    scan_mm = np.asarray(scan, float).reshape(-1, 3) * mm_per_unit
    moved = crop_to_scan(everything, scan_mm)
    out = {f"{prefix}_accuracy_median_mm": cloud_accuracy(moved, scan_mm), f"{prefix}_points": len(moved),
           f"{prefix}_points_all": len(everything)}
    for tau in COMPLETENESS_TAUS_MM:
        out[f"{prefix}_completeness_pct_{tau:g}mm"] = cloud_completeness(moved, scan_mm, tau)
    return out


# --------------------------------------------------------------------------------------------
# A model against the truth


#: The columns :func:`measure_poses` writes, NaN where a model has too few cameras.
#: COLMAP's own comparison (pycolmap.compare_reconstructions, what `colmap model_comparer`
#: prints) beside the harness's: users compare these with their COLMAP numbers.
COLMAP_COLUMNS = ("colmap_rotation_error_median_deg", "colmap_rotation_error_max_deg",
                  "colmap_centre_error_median_mm", "colmap_centre_error_max_mm", "colmap_images_compared")
#: COLMAP's alignment inlier threshold on camera centres, as a fraction of the true ring's radius.
COLMAP_INLIER_FRACTION = 0.05
POSE_COLUMNS = ("pose_rotation_error_median_deg", "pose_rotation_error_max_deg", "pose_centre_error_median_mm",
                "pose_centre_error_max_mm", *(f"pose_auc_{t:g}deg" for t in AUC_THRESHOLDS_DEG),
                "baselines", "baselines_mean_abs_pct_error", "baselines_max_abs_pct_error", "pose_alignment_cameras")


def measure_poses(rec, truth: TruthCameras, truth_name: dict[str, str] | None = None,
                  alignment: str = "least_squares") -> dict:
    """Pose and baseline columns of pycolmap model ``rec`` against ``truth``. ``truth_name``
    maps the model's image names to the truth's (a photos capture renames its views); images
    the truth does not have are left out. The baselines' mean |%E| is ``baselines_mean_abs_pct_error``."""
    return pose_fit(rec, truth, truth_name, alignment)[0]


def pose_fit(rec, truth: TruthCameras, truth_name: dict[str, str] | None = None,
             alignment: str = "least_squares") -> tuple[dict, Similarity | None]:
    """:func:`measure_poses`'s columns and the alignment they were read after (None: too few
    cameras to align)."""
    truth_name = truth_name or {}
    index = truth.index()
    rows = []
    for image in rec.images.values():
        if not image.has_pose:
            continue
        k = index.get(truth_name.get(image.name, image.name))
        if k is None:
            continue
        pose = image.cam_from_world()
        rows.append((k, np.asarray(pose.rotation.matrix(), float), np.asarray(pose.translation, float)))
    rows.sort(key=lambda r: r[0])
    out = {c: math.nan for c in POSE_COLUMNS}
    out.update(colmap_comparison(rec, truth, truth_name))
    out.update(baselines=0, pose_alignment=alignment, pose_alignment_cameras=len(rows))
    if len(rows) < 3:
        return out, None
    ks = np.array([r[0] for r in rows])
    R_est, t_est = np.stack([r[1] for r in rows]), np.stack([r[2] for r in rows])
    C_est = -np.einsum("nji,nj->ni", R_est, t_est)
    R_true, t_true, C_true = truth.R[ks], truth.t[ks], truth.centres[ks]
    try:
        sim, used = align_centres(C_est, C_true, alignment)
    except ValueError:
        return out, None
    rot, cen = pose_errors(R_est, C_est, R_true, C_true, sim)
    mm = truth.mm_per_unit
    out.update(pose_rotation_error_median_deg=float(np.median(rot)), pose_rotation_error_max_deg=float(rot.max()),
               pose_centre_error_median_mm=float(np.median(cen)) * mm, pose_centre_error_max_mm=float(cen.max()) * mm,
               pose_alignment_cameras=int(used.sum()))
    for t, auc in zip(AUC_THRESHOLDS_DEG, pose_auc(relative_pose_errors(R_est, t_est, R_true, t_true))):
        out[f"pose_auc_{t:g}deg"] = auc
    try:
        centre = ring_centre(truth.R, truth.centres)  # of every true camera, registered or not
    except ValueError:
        return out, sim
    pairs = baseline_pairs(C_true, centre)
    if pairs:
        pct = baseline_pct_errors(C_est, C_true, pairs, sim.s)
        out.update(baselines=len(pairs), baselines_mean_abs_pct_error=float(np.mean(np.abs(pct))),
                   baselines_max_abs_pct_error=float(np.max(np.abs(pct))))
    return out, sim


def colmap_comparison(rec, truth: TruthCameras, truth_name: dict[str, str] | None = None) -> dict:
    """COLMAP's comparison of model ``rec`` with the true cameras (the :data:`COLMAP_COLUMNS`):
    ``pycolmap.compare_reconstructions`` aligns the model's camera centres to the truth's
    (``alignment_error="proj_center"``: a truth model has no points to reproject) with an inlier
    threshold of :data:`COLMAP_INLIER_FRACTION` of the true ring's radius, then reads each common
    image's rotation error and centre distance. NaN columns (0 images) where it cannot align."""
    import pycolmap

    out = {c: math.nan for c in COLMAP_COLUMNS}
    out["colmap_images_compared"] = 0
    truth_rec = truth_reconstruction(truth, {v: k for k, v in (truth_name or {}).items()})
    radius = float(np.median(np.linalg.norm(truth.centres - truth.centres.mean(axis=0), axis=1)))
    if len(truth.names) < 3 or not radius > 0:
        return out
    try:
        with redirect_native_stderr(os.devnull):  # COLMAP prints its comparison through glog
            found = pycolmap.compare_reconstructions(rec, truth_rec, alignment_error="proj_center",
                                                     max_proj_center_error=COLMAP_INLIER_FRACTION * radius)
    except (RuntimeError, ValueError):  # too few common images to align
        return out
    if not found or not found.get("errors"):
        return out
    rot = np.array([e.rotation_error_deg for e in found["errors"]], float)
    cen = np.array([e.proj_center_error for e in found["errors"]], float) * truth.mm_per_unit
    out.update(colmap_rotation_error_median_deg=float(np.median(rot)), colmap_rotation_error_max_deg=float(rot.max()),
               colmap_centre_error_median_mm=float(np.median(cen)), colmap_centre_error_max_mm=float(cen.max()),
               colmap_images_compared=len(rot))
    return out
