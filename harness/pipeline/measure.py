"""Measurement of a reconstruction against a render folder's ground truth.

Ground truth is used only to tell which part a reconstructed point belongs to (the majority
part label at the pixels where it was observed) and where it truly is; the lengths and their
percent errors are the subject's own measurement (:meth:`harness.subjects.Subject.measure`,
e.g. the cuboid's planes and corners, the dragonfly's marker rows).

Accuracy beyond lengths: reconstructed points are aligned to their ground-truth positions (the
median object-frame position at their observations) by a robust similarity, giving RMS and
median point error (% of the subject's diagonal) and camera rotation / centre errors.
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

from harness.errors import ConfigError
from harness.geometry import camera_centre, robust_similarity, rotation_angle_deg
from harness.render.folder import load_positions, load_truth
from harness.store.colmap import load_model
from harness.store.layout import PROVENANCE_FILE, images_dir
from harness.subjects import SubjectError, options_from_dict, subject_for
from harness.subjects.base import PointTruth, Subject

# --------------------------------------------------------------------------------------------
# Ground truth lookup


class Truth:
    """A render folder's ground truth, with lazily loaded label and position maps."""

    def __init__(self, folder: Path, verify: bool = True, subject: type[Subject] | None = None):
        self.folder = Path(folder)
        #: The class the user named for a folder made with their own subject (never imported
        #: from the folder's record: see :func:`harness.subjects.recorded_subject`).
        self.subject_class = subject
        self.data = load_truth(self.folder, verify)
        self.views = {v["name"]: v for v in self.data["views"]}
        self.width = self.data["camera"]["width"]
        self.height = self.data["camera"]["height"]
        self._labels: dict[str, np.ndarray] = {}
        self._positions: dict[str, np.ndarray] = {}
        try:
            self.part_ids = {str(name): int(i) for i, name in self.data.get("parts", {}).items()}
        except (AttributeError, TypeError, ValueError):
            raise ConfigError([f"{self.folder}: its ground truth's part labels are not readable"]) from None

    @cached_property
    def subject(self) -> Subject:
        """The subject the folder shows, from its recorded options (ConfigError when they are not
        a known subject's)."""
        try:
            return subject_for(options_from_dict(self.data["scene"], self.subject_class, str(self.folder)))
        except SubjectError as exc:
            raise ConfigError([f"{self.folder}: {exc}"]) from None

    def labels(self, name: str) -> np.ndarray:
        if name not in self._labels:
            self._labels[name] = cv2.imread(str(self.folder / "labels" / name), cv2.IMREAD_UNCHANGED)
        return self._labels[name]

    def positions(self, name: str) -> np.ndarray:
        if name not in self._positions:
            from harness.geometry import Camera

            self._positions[name] = load_positions(self.folder, name, Camera(**self.data["camera"]))
        return self._positions[name]

    @property
    def target_corners(self) -> dict[int, np.ndarray] | None:
        """The exact object-frame corners of the printed targets, by marker id (None: none)."""
        corners = self.data.get("targets_corners_mm")
        return None if corners is None else {int(k): np.array(v, float) for k, v in corners.items()}

    def project(self, name: str, X: np.ndarray) -> np.ndarray:
        """Pixels (of the captured image) where the true camera of view ``name`` sees ``X``."""
        from harness.geometry import Camera, project

        v = self.views[name]
        return project(Camera(**self.data["camera"]), np.array(v["R"]), np.array(v["t"]), X)[0]

    @property
    def known_lengths(self) -> dict[str, float]:
        return dict(self.data["lengths_mm"])

    @property
    def diagonal_mm(self) -> float:
        return float(self.data["diagonal_mm"])


def _interpolate_position(truth: Truth, name: str, u: float, v: float, label: int,
                          row: int, col: int) -> np.ndarray:
    """True position at sub-pixel (u, v): bilinear between the four nearest pixel centres when
    all four see the same part (positions on a plane are smooth), else the containing pixel."""
    pos = truth.positions(name)
    x, y = u - 0.5, v - 0.5
    c0, r0 = int(math.floor(x)), int(math.floor(y))
    if 0 <= c0 < truth.width - 1 and 0 <= r0 < truth.height - 1:
        labels = truth.labels(name)[r0:r0 + 2, c0:c0 + 2]
        if np.all(labels == label):
            a, b = x - c0, y - r0
            p = pos[r0:r0 + 2, c0:c0 + 2].astype(float)
            return ((1 - a) * (1 - b) * p[0, 0] + a * (1 - b) * p[0, 1]
                    + (1 - a) * b * p[1, 0] + a * b * p[1, 1])
    return pos[row, col].astype(float)


def label_points(rec, truth: Truth) -> PointTruth:
    """Label each 3D point by the parts seen at its observations, and look up its true position."""
    scale = {}
    for cam_id, cam in rec.cameras.items():
        scale[cam_id] = (truth.width / cam.width, truth.height / cam.height)
    ids, xyz, parts, gts, votes = [], [], [], [], []
    none, backdrop = truth.part_ids["none"], truth.part_ids["backdrop"]
    n_labels = max(truth.part_ids.values()) + 1
    images = rec.images
    for pid, p in rec.points3D.items():
        seen, pos = [], []
        for el in p.track.elements:
            im = images[el.image_id]
            if im.name not in truth.views:
                continue
            sx, sy = scale[im.camera_id]
            u, v = im.points2D[el.point2D_idx].xy
            col = min(truth.width - 1, max(0, int(u * sx)))
            row = min(truth.height - 1, max(0, int(v * sy)))
            lab = int(truth.labels(im.name)[row, col])
            seen.append(lab)
            if lab not in (none, backdrop):
                pos.append(_interpolate_position(truth, im.name, u * sx, v * sy, lab, row, col))
        if not seen:
            continue
        counts = np.bincount(seen, minlength=n_labels)
        best = int(np.argmax(counts))
        share = counts[best] / len(seen)
        ids.append(pid)
        xyz.append(p.xyz)
        parts.append(best if share > 0.5 else none)
        votes.append(share)
        gts.append(np.median(pos, axis=0) if pos else np.full(3, np.nan))
    return PointTruth(np.array(ids, int), np.array(xyz, float).reshape(-1, 3), np.array(parts, int),
                      np.array(gts, float).reshape(-1, 3), np.array(votes), dict(truth.part_ids))


def label_dense(cloud, truth: Truth) -> PointTruth:
    """Label each dense point by the part seen at the pixel it was measured from (its view's
    label map, read where the point's source pixel falls at the render's resolution), and look up
    its true position there (bilinear between pixel centres that all see that part)."""
    n = len(cloud)
    part = np.full(n, truth.part_ids["none"], int)
    gt = np.full((n, 3), np.nan)
    sx, sy = truth.width / cloud.image_size[0], truth.height / cloud.image_size[1]
    skip = (truth.part_ids["none"], truth.part_ids["backdrop"])
    for k, name in enumerate(cloud.names):
        idx = np.flatnonzero(cloud.view == k)
        if not len(idx) or name not in truth.views:
            continue
        u = cloud.pixel[idx, 0].astype(float) * sx
        v = cloud.pixel[idx, 1].astype(float) * sy
        ok = np.isfinite(u) & np.isfinite(v)
        idx, u, v = idx[ok], u[ok], v[ok]
        col = np.clip(u.astype(int), 0, truth.width - 1)
        row = np.clip(v.astype(int), 0, truth.height - 1)
        labels, pos = truth.labels(name), truth.positions(name)
        lab = labels[row, col].astype(int)
        part[idx] = lab
        x, y = u - 0.5, v - 0.5
        c0 = np.clip(np.floor(x).astype(int), 0, truth.width - 2)
        r0 = np.clip(np.floor(y).astype(int), 0, truth.height - 2)
        same = np.ones(len(idx), bool)
        for dr in (0, 1):
            for dc in (0, 1):
                same &= labels[r0 + dr, c0 + dc] == lab
        a = np.clip(x - c0, 0, 1)[:, None]
        b = np.clip(y - r0, 0, 1)[:, None]
        p = pos.astype(float)
        bilinear = ((1 - a) * (1 - b) * p[r0, c0] + a * (1 - b) * p[r0, c0 + 1]
                    + (1 - a) * b * p[r0 + 1, c0] + a * b * p[r0 + 1, c0 + 1])
        here = np.where(same[:, None], bilinear, p[row, col])
        keep = ~np.isin(lab, skip)
        gt[idx[keep]] = here[keep]
    return PointTruth(np.arange(n), np.asarray(cloud.xyz, float), part, gt, np.ones(n), dict(truth.part_ids))


#: The dense cloud is aligned to the ground truth on at most this many of its points.
DENSE_ALIGN_POINTS = 20000


def point_errors(points: PointTruth, truth: Truth, max_fit: int | None = None) -> dict:
    """Robust similarity of reconstructed points to their true positions: RMS and median point
    error as % of the subject's diagonal (fitted on ``max_fit`` evenly spaced points at most)."""
    ok = np.flatnonzero(np.all(np.isfinite(points.gt_xyz), axis=1))
    out = {"aligned_points": int(len(ok)), "rms_point_error_pct_diag": math.nan,
           "median_point_error_pct_diag": math.nan}
    if len(ok) < 3:
        return out
    fit = ok if not max_fit or len(ok) <= max_fit else ok[np.linspace(0, len(ok) - 1, max_fit).astype(int)]
    sim, inliers = robust_similarity(points.xyz[fit], points.gt_xyz[fit])
    r = np.linalg.norm(sim.apply(points.xyz[ok]) - points.gt_xyz[ok], axis=1)
    diag = truth.diagonal_mm
    out["rms_point_error_pct_diag"] = float(np.sqrt(np.mean(r ** 2)) / diag * 100)
    out["median_point_error_pct_diag"] = float(np.median(r) / diag * 100)
    out["alignment_inlier_pct"] = float(100 * inliers.mean())
    out["_similarity"] = sim
    return out


# --------------------------------------------------------------------------------------------
# The measurement


def alignment_errors(rec, points: PointTruth, truth: Truth) -> dict:
    """Robust similarity alignment of reconstructed to true points; point and camera errors."""
    out = {"aligned_points": 0, "rms_point_error_pct_diag": math.nan, "median_point_error_pct_diag": math.nan,
           "mean_rotation_error_deg": math.nan, "max_rotation_error_deg": math.nan, "mean_centre_error_mm": math.nan}
    out.update(point_errors(points, truth))
    sim = out.pop("_similarity", None)
    if sim is None:
        return out
    rot, cen = [], []
    for im in rec.images.values():
        if not im.has_pose or im.name not in truth.views:
            continue
        v = truth.views[im.name]
        R_gt, t_gt = np.array(v["R"]), np.array(v["t"])
        pose = im.cam_from_world()
        R_est = pose.rotation.matrix() @ sim.R.T
        C_est = sim.apply(camera_centre(pose.rotation.matrix(), pose.translation)[None])[0]
        rot.append(rotation_angle_deg(R_est @ R_gt.T))
        cen.append(float(np.linalg.norm(C_est - camera_centre(R_gt, t_gt))))
    if rot:
        out["mean_rotation_error_deg"] = float(np.mean(rot))
        out["max_rotation_error_deg"] = float(np.max(rot))
        out["mean_centre_error_mm"] = float(np.mean(cen))
    return out


def measure_reconstruction(rec, truth: Truth, reference: str | None = None,
                           points: PointTruth | None = None) -> dict:
    """Every measurement of a pycolmap Reconstruction against a render's ground truth: the
    subject's lengths scaled to ``reference`` (None: the subject's default) and the alignment
    (``points``: the model's points labelled by :func:`label_points`, when already done)."""
    subject = truth.subject
    points = label_points(rec, truth) if points is None else points
    row = subject.measure(points, truth.known_lengths, reference or (subject.references or (None,))[0])
    row.update(alignment_errors(rec, points, truth))
    return row


#: A part's ground-truth surface sample counts as covered when a dense point (aligned to the
#: truth) lies within this share of the subject's diagonal of it.
COVERAGE_PCT_DIAG = 1.0
#: Columns of a subject's measurement that are the same whichever points it ran on.
_SHARED = ("reference_length",)


def dense_coverage(points: PointTruth, truth: Truth, similarity) -> dict:
    """Per part, the share (%) of the subject's ground-truth surface samples that have an aligned
    dense point within ``COVERAGE_PCT_DIAG`` % of the diagonal."""
    from scipy.spatial import cKDTree

    samples = truth.subject.truth_points()
    aligned = similarity.apply(points.xyz[points.part != points.part_ids["none"]])
    out = {}
    if not len(aligned):
        return {f"dense_coverage_{p}_pct": 0.0 for p in truth.subject.parts}
    tree = cKDTree(aligned)
    dist, _ = tree.query(samples.points, k=1, distance_upper_bound=COVERAGE_PCT_DIAG / 100 * truth.diagonal_mm)
    names = np.array(samples.parts)
    for part in truth.subject.parts:
        sel = names == part
        if sel.any():
            out[f"dense_coverage_{part}_pct"] = float(100 * np.isfinite(dist[sel]).mean())
    return out


def measure_dense(cloud, truth: Truth, reference: str | None = None, scale_mm: float | None = None,
                  bars_error: float | None = None) -> dict:
    """The subject's measurement on the dense cloud, labelled by the render's ground truth:
    every column of the sparse measurement prefixed ``dense_`` (with the figures that need the
    targets' scale, ``scale_mm`` mm per model unit), the points per part, their alignment to the
    truth and the coverage of each part. A subject with no lengths of its own (a mesh) keeps its
    scale bars' mean |%E| (``bars_error``: the targets are triangulated from the images, not
    from either cloud) as its dense error too, as its sparse one does."""
    subject = truth.subject
    points = label_dense(cloud, truth)
    row = {"dense_points": len(cloud)}
    measured = subject.measure(points, truth.known_lengths, reference or (subject.references or (None,))[0])
    if not subject.references and bars_error is not None:
        measured["mean_abs_pct_error"] = bars_error
    measured.update(subject.vdi(points, math.nan if scale_mm is None else scale_mm))
    for k, v in measured.items():
        if k not in _SHARED and not k.startswith("points_"):
            row[f"dense_{k}"] = v
    names = {v: k for k, v in points.part_ids.items()}
    counts = np.bincount(points.part, minlength=max(names) + 1)
    for pid, name in sorted(names.items()):
        if name not in ("none", "backdrop"):
            row[f"dense_points_{name}"] = int(counts[pid])
    errors = point_errors(points, truth, DENSE_ALIGN_POINTS)
    sim = errors.pop("_similarity", None)
    row.update({f"dense_{k}": v for k, v in errors.items()})
    if sim is not None:
        row.update(dense_coverage(points, truth, sim))
    return row


def measure_with_targets(rec, scene, capture_dir: Path, truth: Truth | None, reference: str | None = None,
                         gate_px: float = 2.0, cloud=None, alignment: str = "least_squares") -> tuple[dict, dict | None]:
    """Everything measurable of a model of a capture: against ground truth where there is one
    (a render), and by the scene's targets where it has any; ``(columns, targets detail)``.

    A subject with no lengths of its own (a mesh, photographs) takes the scale bars' mean |%E|
    as its ``mean_abs_pct_error``. With ``cloud`` (a dense cloud in the model's frame) and ground
    truth, the dense measurement's columns follow (:func:`measure_dense`).
    """
    from harness.subjects import get_subject
    from harness.targets.triangulate import measure_targets

    row: dict = {}
    points = label_points(rec, truth) if truth is not None else None
    if truth is not None:
        row.update(measure_reconstruction(rec, truth, reference, points))
    detail = None
    if scene.targets is not None:
        bars, detail = measure_targets(rec, images_dir(capture_dir), scene.targets, gate_px,
                                       truth.target_corners if truth else None, truth.project if truth else None)
        row.update(bars)
        if not get_subject(scene.type).references:
            row["mean_abs_pct_error"] = bars["bars_mean_abs_pct_error"]
            row["reference_length"] = scene.targets.reference
            row["measure_notes"] = "; ".join(n for n in (row.get("measure_notes"), bars["bars_notes"]) if n)
    if getattr(scene, "truth", None) is not None:  # photographs against their calibrated cameras
        from harness.render.capture import photo_sources
        from harness.truth.accuracy import measure_cloud, pose_fit
        from harness.truth.cameras import read_truth

        cameras = read_truth(Path(scene.truth.model), scene.truth.units)
        poses, sim = pose_fit(rec, cameras, photo_sources(capture_dir), alignment)
        row.update(poses)
        if scene.truth.cloud and sim is not None:  # the reference scan, in the truth's frame and units
            from harness.store.ply import read_ply

            try:
                scan = read_ply(Path(scene.truth.cloud)).xyz
            except ValueError as exc:
                raise ConfigError([f"scene.truth.cloud: {exc}"]) from None
            sparse = np.array([p.xyz for p in rec.points3D.values()], float).reshape(-1, 3)
            row.update(measure_cloud(sparse, sim, scan, cameras.mm_per_unit, "cloud"))
            if cloud is not None:
                row.update(measure_cloud(cloud.xyz, sim, scan, cameras.mm_per_unit, "dense_cloud"))
        row["photos_given"] = len(photo_sources(capture_dir))
        row["mean_abs_pct_error"] = row["baselines_mean_abs_pct_error"]
        row["reference_length"] = "camera baselines"
        if not row["baselines"]:
            row["measure_notes"] = "; ".join(n for n in (row.get("measure_notes"), "no registered camera pair "
                                             f"{90:g} degrees apart: no baseline to measure") if n)
    if truth is not None:
        scale = detail.get("scale_mm_per_unit") if detail else None
        row.update(truth.subject.vdi(points, math.nan if scale is None else scale))
        if cloud is not None:  # the dense cloud (harness.pipeline.dense), in the model's frame
            row.update(measure_dense(cloud, truth, reference, scale, row.get("bars_mean_abs_pct_error")))
    return row, detail


#: ``harness measure`` refuses a model whose points or cameras are this far from the render's
#: ground truth: it was made from another scene. A real reconstruction is within a few tenths of
#: a percent (docs/results); a 60 x 40 x 30 model against a 30 mm cube's render is 7-12 %.
MISMATCH_POINT_PCT_DIAG = 5.0
MISMATCH_CENTRE_PCT_DISTANCE = 5.0
def provenance(model_dir: Path) -> dict | None:
    """What a sweep recorded about where a model came from (its cell's provenance.json)."""
    import json

    model_dir = Path(model_dir)
    for folder in (model_dir, model_dir.parent, model_dir.parent.parent):
        try:
            data = json.loads((folder / PROVENANCE_FILE).read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict):
            return data
    return None


def check_belongs(rec, truth: Truth, origin: dict | None) -> str | None:
    """Why the model cannot have been reconstructed from this render's images (None if it can):
    its recorded render (``origin``, see :func:`provenance`) differs, its image names are not the
    render's, or its cameras' aspect ratio or size are not the render's (downsampling is allowed)."""
    key = truth.data.get("capture_key")
    if origin and key and origin.get("capture_key") != key:
        return (f"it was reconstructed from render folder {origin.get('render_dir')} "
                f"(capture {origin.get('capture_key')}), not {truth.folder} (capture {key})")
    names = [im.name for im in rec.images.values()]
    foreign = [n for n in names if n not in truth.views]
    if foreign:
        return f"{len(foreign)} of its {len(names)} images are not views of this render (e.g. {foreign[0]})"
    for cam in rec.cameras.values():
        if cam.width > truth.width or abs(cam.width / cam.height - truth.width / truth.height) > 0.01:
            return (f"its camera is {cam.width} x {cam.height} px; the render is {truth.width} x "
                    f"{truth.height} (a model may be downsampled, not larger or of another shape)")
    return None


def load_cloud(path: Path, rec):
    """A dense cloud in the frame of model ``rec``: this harness's ``dense.ply`` as written, or
    another tool's PLY (COLMAP's fused.ply, ...), each point then sourced from the registered
    view nearest it that sees it. ConfigError when the file is not a readable point cloud."""
    from harness.pipeline import dense

    try:
        cloud = dense.read_ply(Path(path))
    except (OSError, ValueError) as exc:
        raise ConfigError([f"{path}: not a readable point cloud: {exc}"]) from None
    names = {im.name for im in rec.images.values() if im.has_pose}
    if len(cloud.names) and not set(cloud.names) <= {im.name for im in rec.images.values()}:
        raise ConfigError([f"{path}: its points come from images the model does not have "
                           f"(e.g. {sorted(set(cloud.names) - names)[0]})"])
    if (cloud.view < 0).any():
        views = dense._views(rec)
        cloud.view, cloud.pixel = dense.nearest_views(views, cloud.xyz)
        cloud.names = tuple(v.name for v in views)
        cloud.image_size = (views[0].camera.width, views[0].camera.height)
    return cloud


def main(model_dir: Path, scene_dir: Path, reference: str | None = None, force: bool = False,
         dense_cloud: Path | None = None, subject: type[Subject] | None = None) -> dict:
    """Measure the COLMAP model in ``model_dir`` against the render folder ``scene_dir``, and the
    dense cloud ``dense_cloud`` (a PLY in the model's frame) too when given.

    Refuses (ConfigError) a model that does not belong to the render, and an unknown reference
    length. Without a sweep's record of where the model came from, a model whose points or
    cameras are far from the render's ground truth (another scene's model) is refused too,
    unless ``force``. ``subject``: the class of the user's own subject, for a render folder made
    with one (its recorded name is only compared with it; nothing the folder names is imported).
    """
    truth = Truth(scene_dir, subject=subject)
    subject = truth.subject
    if reference is not None and reference not in subject.references:
        raise ConfigError([f"--reference {reference!r}: not a reference length of this {subject.name}; accepted: "
                           f"{', '.join(sorted(subject.references))}"])
    rec = load_model(model_dir)
    origin = provenance(Path(model_dir))
    why = check_belongs(rec, truth, origin)
    if why:
        raise ConfigError([f"{model_dir}: does not belong to {scene_dir}: {why}"])
    cloud = load_cloud(dense_cloud, rec) if dense_cloud is not None else None
    row, _ = measure_with_targets(rec, subject.options, scene_dir, truth, reference, cloud=cloud)
    if not force and not (origin and origin.get("capture_key") == truth.data.get("capture_key")):
        point = row.get("median_point_error_pct_diag", math.nan)
        centre = row.get("mean_centre_error_mm", math.nan) / truth.data["capture"]["distance_mm"] * 100
        if (math.isfinite(point) and point > MISMATCH_POINT_PCT_DIAG) or \
                (math.isfinite(centre) and centre > MISMATCH_CENTRE_PCT_DISTANCE):
            raise ConfigError([f"{model_dir}: does not look like a reconstruction of {scene_dir}: its points are "
                               f"{point:.1f} % of the diagonal and its cameras {centre:.1f} % of the camera "
                               f"distance from the ground truth (a real reconstruction is within a few tenths); "
                               f"--force measures it anyway"])
    return row
