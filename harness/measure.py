"""Measurement: the cuboid's six lengths from reconstructed geometry, percent length error and
alignment accuracy against the render's ground truth.

Lengths (paper Fig. 2: two edges per dimension, at different places), in the object frame
where the cuboid spans x in [-X/2, X/2], y in [-Y/2, Y/2], z in [0, Z]:

* ``x1``: top edge of the +y face;        ``x2``: bottom edge of the -y face;
* ``y1``: top edge of the +x face;        ``y2``: bottom edge of the -x face;
* ``z1``: vertical edge where +x meets +y; ``z2``: vertical edge where -x meets -y.

Each corner is the intersection of three planes fitted robustly to the reconstructed points of
the faces that meet there; the bottom face is the turntable's plane. Ground truth is used only
to tell which face a reconstructed point belongs to: the majority part label at the pixels
where it was observed. The model is scaled so the reference length (default y1) has its known
value, and each other length gets the paper's Eq. 6, ``%E = (known - measured) / known x 100``.

Accuracy beyond lengths: reconstructed points are aligned to their ground-truth positions (the
median object-frame position at their observations) by a robust similarity, giving RMS and
median point error (% of the cuboid's diagonal) and camera rotation / centre errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .capture import load_truth
from .errors import ConfigError
from .config import LENGTH_NAMES
from .geometry import camera_centre, robust_similarity, rotation_angle_deg
from .scene import PART_IDS, PARTS

#: For each length, the two corners it joins; each corner is the three planes meeting there.
LENGTH_CORNERS = {
    "x1": (("+x", "+y", "top"), ("-x", "+y", "top")),
    "x2": (("+x", "-y", "bottom"), ("-x", "-y", "bottom")),
    "y1": (("+x", "+y", "top"), ("+x", "-y", "top")),
    "y2": (("-x", "+y", "bottom"), ("-x", "-y", "bottom")),
    "z1": (("+x", "+y", "top"), ("+x", "+y", "bottom")),
    "z2": (("-x", "-y", "top"), ("-x", "-y", "bottom")),
}
PLANE_PARTS = {"+x": "+x", "-x": "-x", "+y": "+y", "-y": "-y", "top": "top", "bottom": "turntable"}
MIN_PLANE_POINTS = 6


# --------------------------------------------------------------------------------------------
# Pure metric functions


def percent_error(known: float, measured: float) -> float:
    """The paper's Eq. 6: ``(known - measured) / known x 100``."""
    return (known - measured) / known * 100.0


def scaled_percent_errors(measured: dict[str, float], known: dict[str, float],
                          reference: str) -> dict[str, float]:
    """Scale ``measured`` so ``reference`` equals its known value; Eq. 6 for every other length.

    Lengths that are NaN stay NaN; if the reference is NaN, every error is NaN.
    """
    ref = measured.get(reference, math.nan)
    scale = known[reference] / ref if ref and math.isfinite(ref) else math.nan
    return {k: percent_error(known[k], scale * v) for k, v in measured.items() if k != reference}


def mean_abs(values) -> float:
    vals = [abs(v) for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(vals)) if vals else math.nan


def fit_plane(points: np.ndarray, k: float = 3.0, iterations: int = 20) -> tuple[np.ndarray, float, np.ndarray]:
    """Robust plane ``n . x = d`` through ``points (N, 3)``; returns ``(n, d, inlier mask)``.

    Total least squares (SVD) refitted on the points within ``k`` robust standard deviations
    (1.4826 x median absolute distance) until the inlier set stops changing. Scale-free, so it
    works on a reconstruction in arbitrary units.
    """
    points = np.asarray(points, float)
    if len(points) < 3:
        raise ValueError(f"a plane needs at least 3 points, got {len(points)}")
    mask = np.ones(len(points), bool)
    spread = np.linalg.norm(points - points.mean(0), axis=1).max() + 1e-300
    for _ in range(iterations):
        c = points[mask].mean(0)
        _, _, vt = np.linalg.svd(points[mask] - c, full_matrices=False)
        n = vt[-1]
        d = float(n @ c)
        r = np.abs(points @ n - d)
        sigma = 1.4826 * np.median(r[mask])
        new = r <= max(k * sigma, 1e-9 * spread)
        if new.sum() < 3 or np.array_equal(new, mask):
            break
        mask = new
    return n, d, mask


def intersect_planes(planes: list[tuple[np.ndarray, float]]) -> np.ndarray:
    """The point where three planes ``n . x = d`` meet."""
    A = np.array([p[0] for p in planes])
    b = np.array([p[1] for p in planes])
    if abs(np.linalg.det(A)) < 1e-9:
        raise ValueError("planes are (nearly) parallel; no unique corner")
    return np.linalg.solve(A, b)


def cuboid_lengths(planes: dict[str, tuple[np.ndarray, float]]) -> tuple[dict[str, float], dict[str, str]]:
    """The six lengths from fitted planes; lengths needing a missing plane are NaN with a reason."""
    lengths, reasons = {}, {}
    for name, (c1, c2) in LENGTH_CORNERS.items():
        missing = sorted({p for p in c1 + c2 if p not in planes})
        if missing:
            lengths[name] = math.nan
            reasons[name] = "no plane for " + ", ".join(missing)
            continue
        try:
            a = intersect_planes([planes[p] for p in c1])
            b = intersect_planes([planes[p] for p in c2])
        except ValueError as exc:
            lengths[name], reasons[name] = math.nan, str(exc)
            continue
        lengths[name] = float(np.linalg.norm(a - b))
    return lengths, reasons


# --------------------------------------------------------------------------------------------
# Ground truth lookup


class Truth:
    """A render folder's ground truth, with lazily loaded label and position maps."""

    def __init__(self, folder: Path, verify: bool = True):
        self.folder = Path(folder)
        self.data = load_truth(self.folder, verify)
        self.views = {v["name"]: v for v in self.data["views"]}
        self.width = self.data["camera"]["width"]
        self.height = self.data["camera"]["height"]
        self._labels: dict[str, np.ndarray] = {}
        self._positions: dict[str, np.ndarray] = {}

    def labels(self, name: str) -> np.ndarray:
        if name not in self._labels:
            self._labels[name] = cv2.imread(str(self.folder / "labels" / name), cv2.IMREAD_UNCHANGED)
        return self._labels[name]

    def positions(self, name: str) -> np.ndarray:
        if name not in self._positions:
            self._positions[name] = np.load(self.folder / "positions" / name.replace(".png", ".npz"))["position"]
        return self._positions[name]

    @property
    def known_lengths(self) -> dict[str, float]:
        return dict(self.data["lengths_mm"])

    @property
    def diagonal_mm(self) -> float:
        if "diagonal_mm" in self.data:
            return float(self.data["diagonal_mm"])
        return float(np.linalg.norm(self.data["scene"]["size_mm"]))


@dataclass
class PointTruth:
    """Per reconstructed point: its xyz, majority part label and ground-truth position."""

    ids: np.ndarray
    xyz: np.ndarray
    part: np.ndarray
    gt_xyz: np.ndarray  # NaN where no observation saw the subject or turntable
    vote: np.ndarray = field(default_factory=lambda: np.zeros(0))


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
            if lab not in (PART_IDS["none"], PART_IDS["backdrop"]):
                pos.append(_interpolate_position(truth, im.name, u * sx, v * sy, lab, row, col))
        if not seen:
            continue
        counts = np.bincount(seen, minlength=len(PARTS))
        best = int(np.argmax(counts))
        share = counts[best] / len(seen)
        ids.append(pid)
        xyz.append(p.xyz)
        parts.append(best if share > 0.5 else PART_IDS["none"])
        votes.append(share)
        gts.append(np.median(pos, axis=0) if pos else np.full(3, np.nan))
    return PointTruth(np.array(ids, int), np.array(xyz, float).reshape(-1, 3), np.array(parts, int),
                      np.array(gts, float).reshape(-1, 3), np.array(votes))


# --------------------------------------------------------------------------------------------
# The measurement


def measure_points(points: PointTruth, known: dict[str, float], reference: str) -> dict:
    """Lengths and percent errors from labelled reconstructed points (units arbitrary)."""
    planes, notes = {}, []
    plane_counts = {}
    for plane, part in PLANE_PARTS.items():
        sel = points.xyz[points.part == PART_IDS[part]]
        plane_counts[plane] = len(sel)
        if len(sel) < MIN_PLANE_POINTS:
            notes.append(f"{plane}: {len(sel)} points")
            continue
        n, d, _ = fit_plane(sel)
        planes[plane] = (n, d)
    lengths, reasons = cuboid_lengths(planes)
    errors = scaled_percent_errors(lengths, known, reference)
    ref = lengths.get(reference, math.nan)
    scale = known[reference] / ref if ref and math.isfinite(ref) else math.nan
    row: dict = {}
    for name in LENGTH_NAMES:
        row[f"length_{name}_mm"] = scale * lengths[name] if math.isfinite(scale) else math.nan
    for name, e in errors.items():
        row[f"pct_error_{name}"] = e
    row["mean_abs_pct_error"] = mean_abs(errors.values())
    row["reference_length"] = reference
    for plane, count in plane_counts.items():
        row[f"points_{plane}"] = count
    why = []
    for name in LENGTH_NAMES:
        if name in reasons:
            why.append(f"{name}: {reasons[name]}")
    if not math.isfinite(scale):
        why.append(f"reference {reference} unmeasurable")
    row["measure_notes"] = "; ".join(why + ([f"too few points on {', '.join(notes)}"] if notes else []))
    return row


def marker_edges(a: np.ndarray, b: np.ndarray, window: float = 0.08, support: int = 3,
                 ring_ratio: float | None = None, tolerance: float = 0.25) -> tuple[float, float, dict]:
    """Inner- and outer-edge distances between two planar markers from their points (any units).

    Both markers' points are fitted by one robust plane; the marker axis is the in-plane
    direction from marker A's ring centre to B's (each the midpoint of its rows, both ways,
    refined from the medians). Along it, each marker's edge rows are
    its extreme points: an edge is the median coordinate of the outermost run of at least
    ``support`` points lying within ``window`` x that marker's extent, which picks the row of
    dots there, is robust to a missing dot, and skips an isolated mis-triangulated stray
    beyond the row. With the printed design's ``ring_ratio`` = (outer - inner) / (outer + inner)
    (row spacing over centre distance), ``details["resolved"]`` says whether the measured
    ratio is within ``tolerance`` of it: a plausibility gate only (it never enters the value);
    when the dots were not reconstructed the rows found are the speckle's and it fails.
    Returns ``(inner, outer, details)``.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 3 or len(b) < 3:
        raise ValueError(f"each marker needs at least 3 points, got {len(a)} and {len(b)}")
    n, _, inliers = fit_plane(np.concatenate([a, b]))
    a, b = a[inliers[:len(a)]], b[inliers[len(a):]]  # off-plane points are mis-triangulated
    # In-plane coordinates: e1 roughly from A to B, e2 across.
    d = np.median(b, axis=0) - np.median(a, axis=0)
    e1 = d - (d @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    pa, pb = np.c_[a @ e1, a @ e2], np.c_[b @ e1, b @ e2]

    def edge(t: np.ndarray, high: bool) -> float:
        # The row is the outermost run of at least `support` points within the window: an
        # isolated stray beyond it is skipped, a row with a missing dot is still found.
        t = np.sort(-t if high else t)
        w = window * (t[-1] - t[0])
        for i in range(len(t)):
            run = t[(t >= t[i]) & (t <= t[i] + w)]
            if len(run) >= min(support, len(t)):
                return float(-np.median(run) if high else np.median(run))
        return float(-t[0] if high else t[0])

    def centre(p: np.ndarray, u: np.ndarray) -> np.ndarray:
        v = np.array([-u[1], u[0]])
        tu, tv = p @ u, p @ v
        return 0.5 * (edge(tu, False) + edge(tu, True)) * u + 0.5 * (edge(tv, False) + edge(tv, True)) * v

    # The axis joins the two rings' centres (midpoints of their rows both ways), refined twice
    # from the first guess; rows are then located along it.
    u = np.array([1.0, 0.0])
    for _ in range(3):
        u = centre(pb, u) - centre(pa, u)
        u /= np.linalg.norm(u)
    ta, tb = pa @ u, pb @ u
    a_in, a_out, b_in, b_out = edge(ta, True), edge(ta, False), edge(tb, False), edge(tb, True)
    axis = u[0] * e1 + u[1] * e2
    inner, outer = b_in - a_in, b_out - a_out
    resolved = True
    if ring_ratio is not None:
        # Each ring's row spacing against the centre distance, both from the points, beside the
        # printed design's: when the dots were not reconstructed the "rows" found are the
        # speckle's edges, about half as far apart.
        measured = (outer - inner) / (outer + inner)
        resolved = abs(measured / ring_ratio - 1) <= tolerance
    return inner, outer, {"axis": axis, "normal": n, "resolved": resolved}


def measure_markers(points: PointTruth, known: dict[str, float]) -> dict:
    """The dragonfly scene's lengths: inner-edge distance scaled by the outer-edge distance.

    As in the paper, the outer distance is the normaliser (it gets no error of its own) and
    the inner distance is the evaluated length: ``pct_error_inner`` is Eq. 6 on it.
    """
    a = points.xyz[points.part == PART_IDS["marker_a"]]
    b = points.xyz[points.part == PART_IDS["marker_b"]]
    row = {"length_inner_mm": math.nan, "length_outer_mm": math.nan, "pct_error_inner": math.nan,
           "mean_abs_pct_error": math.nan, "reference_length": "outer",
           "points_marker_a": len(a), "points_marker_b": len(b), "measure_notes": ""}
    if len(a) < 6 or len(b) < 6:
        row["measure_notes"] = f"too few points on the markers: A {len(a)}, B {len(b)}"
        return row
    design = (known["outer"] - known["inner"]) / (known["outer"] + known["inner"])
    inner, outer, details = marker_edges(a, b, ring_ratio=design)
    if not details["resolved"]:
        row["measure_notes"] = (f"marker rows not resolved (A {len(a)}, B {len(b)} points): the ring spacing "
                                f"found is over 25 % off the printed design's, so the dots were not reconstructed")
        return row
    scale = known["outer"] / outer
    row["length_inner_mm"], row["length_outer_mm"] = scale * inner, known["outer"]
    row["pct_error_inner"] = percent_error(known["inner"], scale * inner)
    row["mean_abs_pct_error"] = abs(row["pct_error_inner"])
    return row


def alignment_errors(rec, points: PointTruth, truth: Truth) -> dict:
    """Robust similarity alignment of reconstructed to true points; point and camera errors."""
    ok = np.all(np.isfinite(points.gt_xyz), axis=1)
    out = {"aligned_points": int(ok.sum()), "rms_point_error_pct_diag": math.nan,
           "median_point_error_pct_diag": math.nan, "mean_rotation_error_deg": math.nan,
           "max_rotation_error_deg": math.nan, "mean_centre_error_mm": math.nan}
    if ok.sum() < 3:
        return out
    sim, inliers = robust_similarity(points.xyz[ok], points.gt_xyz[ok])
    r = np.linalg.norm(sim.apply(points.xyz[ok]) - points.gt_xyz[ok], axis=1)
    diag = truth.diagonal_mm
    # RMS over all aligned points (outliers included: they are part of the model's error);
    # the median is the robust figure.
    out["rms_point_error_pct_diag"] = float(np.sqrt(np.mean(r ** 2)) / diag * 100)
    out["median_point_error_pct_diag"] = float(np.median(r) / diag * 100)
    out["alignment_inlier_pct"] = float(100 * inliers.mean())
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


def measure_reconstruction(rec, truth: Truth, reference: str = "y1") -> dict:
    """Every measurement of a pycolmap Reconstruction against a render's ground truth
    (the cuboid's six lengths, or the dragonfly markers' inner distance; ``reference`` is the
    cuboid's normalising length)."""
    points = label_points(rec, truth)
    if truth.data["scene"].get("type") == "dragonfly":
        row = measure_markers(points, truth.known_lengths)
    else:
        row = measure_points(points, truth.known_lengths, reference)
    row.update(alignment_errors(rec, points, truth))
    return row


#: ``harness measure`` refuses a model whose points or cameras are this far from the render's
#: ground truth: it was made from another scene. A real reconstruction is within a few tenths of
#: a percent (docs/results); a 60 x 40 x 30 model against a 30 mm cube's render is 7-12 %.
MISMATCH_POINT_PCT_DIAG = 5.0
MISMATCH_CENTRE_PCT_DISTANCE = 5.0
MODEL_FILES = ("cameras", "images", "points3D")


def _probe_model(model_dir: Path) -> None:
    """Read the model once in a child process: a damaged COLMAP file can abort the reader
    natively, which must become a message, not the end of this process."""
    import subprocess
    import sys

    code = "import sys, pycolmap; pycolmap.Reconstruction(sys.argv[1])"
    try:
        proc = subprocess.run([sys.executable, "-c", code, str(model_dir)], capture_output=True, text=True,
                              timeout=600)
    except subprocess.TimeoutExpired:
        raise ConfigError([f"{model_dir}: reading the model did not finish in 10 minutes"]) from None
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        why = lines[-1] if lines else f"the reader died (exit {proc.returncode})"
        raise ConfigError([f"{model_dir}: not a readable COLMAP model: {why[:200]}"])


def load_model(model_dir: Path):
    """A COLMAP model folder as a pycolmap Reconstruction; ConfigError when it is missing,
    empty or damaged."""
    import pycolmap

    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise ConfigError([f"{model_dir}: no such model folder"])
    missing = [n for n in MODEL_FILES
               if not (model_dir / f"{n}.bin").is_file() and not (model_dir / f"{n}.txt").is_file()]
    if missing:
        raise ConfigError([f"{model_dir}: not a COLMAP model (no {', '.join(m + '.bin' for m in missing)}); "
                           f"a model folder is what the mapper writes, e.g. a cell's sparse/0"])
    _probe_model(model_dir)
    try:
        rec = pycolmap.Reconstruction(str(model_dir))
    except Exception as exc:  # pycolmap raises IndexError, MemoryError, ValueError on bad files
        raise ConfigError([f"{model_dir}: not a readable COLMAP model: {type(exc).__name__}: {exc}"]) from None
    if rec.num_reg_images() == 0 or rec.num_points3D() == 0:
        raise ConfigError([f"{model_dir}: the model is empty ({rec.num_reg_images()} registered images, "
                           f"{rec.num_points3D()} points)"])
    return rec


def provenance(model_dir: Path) -> dict | None:
    """What a sweep recorded about where a model came from (its cell's provenance.json)."""
    import json

    from .sweep import PROVENANCE

    model_dir = Path(model_dir)
    for folder in (model_dir, model_dir.parent, model_dir.parent.parent):
        try:
            data = json.loads((folder / PROVENANCE).read_text())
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


def main(model_dir: Path, scene_dir: Path, reference: str = "y1", force: bool = False) -> dict:
    """Measure the COLMAP model in ``model_dir`` against the render folder ``scene_dir``.

    Refuses (ConfigError) a model that does not belong to the render, and an unknown reference
    length. Without a sweep's record of where the model came from, a model whose points or
    cameras are far from the render's ground truth (another scene's model) is refused too,
    unless ``force``.
    """
    truth = Truth(scene_dir)
    dragonfly = truth.data["scene"].get("type") == "dragonfly"
    if not dragonfly and reference not in truth.known_lengths:
        raise ConfigError([f"--reference {reference!r}: not a length of this scene; accepted: "
                           f"{', '.join(sorted(truth.known_lengths))}"])
    rec = load_model(model_dir)
    origin = provenance(Path(model_dir))
    why = check_belongs(rec, truth, origin)
    if why:
        raise ConfigError([f"{model_dir}: does not belong to {scene_dir}: {why}"])
    row = measure_reconstruction(rec, truth, reference)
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
