"""Ground truth as real photograph sets carry it: calibrated cameras, as a COLMAP model.

Middlebury's, DTU's, ETH3D's and Tanks and Temples' sets come with the true camera of every
photograph (and sometimes a reference scan) instead of printed targets. A reconstruction is
measured against them after a similarity alignment of its camera centres to the true ones:

* :func:`align_centres`: least squares over all registered cameras (Umeyama's closed form, as
  ``pycolmap.estimate_sim3d``, which returns nothing for the coplanar centres of a ring), or a
  robust variant: least trimmed squares on the best-fitting 75 %, then every camera within
  three robust standard deviations of that fit (:func:`harness.geometry.trimmed_similarity`);
* :func:`pose_errors`: each camera's rotation error (degrees) and centre error (truth units)
  after the alignment;
* :func:`relative_pose_errors` and :func:`pose_auc`: the Image Matching Challenge's accuracy,
  the area under the curve of each registered pair's larger relative rotation and translation
  direction error, up to 1, 2 and 5 degrees (no alignment: relative poses are frame-free);
* :func:`baseline_pairs` and :func:`baseline_pct_errors`: the paper's Eq. 6 on lengths that the
  truth knows: the distances between true camera centres of pairs at least 90 degrees apart
  around the object's centre (:func:`ring_centre`), measured as the aligned model's centre
  distance times the alignment's scale. Long, well-spread baselines are the lengths a turntable
  set has in every photograph, as the cuboid's edges are in a render; their error is the
  model's shape and scale error across the object, the quantity the study compares.

Every metric is a pure function of arrays; :func:`measure_poses` applies them to a model.
:func:`import_middlebury` turns a Middlebury ``*_par.txt`` into a truth model.
"""

from __future__ import annotations

import functools
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .geometry import Similarity, trimmed_similarity, umeyama

#: Millimetres per unit of a truth model.
UNITS = {"m": 1000.0, "cm": 10.0, "mm": 1.0}
#: The relative-pose AUC thresholds, degrees (the Image Matching Challenge's).
AUC_THRESHOLDS_DEG = (1.0, 2.0, 5.0)
#: Camera pairs at least this far apart around the object's centre give the baselines.
BASELINE_MIN_ANGLE_DEG = 90.0
ALIGNMENTS = ("least_squares", "robust")
#: Camera models whose first parameters are in pixels (focal lengths, then the principal
#: point), by how many: what scales when the photographs are resized.
PIXEL_PARAMS = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "SIMPLE_RADIAL": 3, "RADIAL": 3, "OPENCV": 4,
                "FULL_OPENCV": 4, "SIMPLE_RADIAL_FISHEYE": 3, "RADIAL_FISHEYE": 3, "OPENCV_FISHEYE": 4}


@dataclass(frozen=True)
class TruthCameras:
    """The calibrated cameras of a photograph set: per image (by file name) its ``cam_from_world``
    rotation and translation and its camera (COLMAP model name, width, height, parameters), in
    a frame of ``mm_per_unit`` millimetres a unit."""

    names: tuple[str, ...]
    R: np.ndarray  # (n, 3, 3)
    t: np.ndarray  # (n, 3)
    cameras: tuple[tuple[str, int, int, tuple[float, ...]], ...]
    mm_per_unit: float = 1.0

    @property
    def centres(self) -> np.ndarray:
        return -np.einsum("nji,nj->ni", self.R, self.t)

    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}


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


# --------------------------------------------------------------------------------------------
# Reading and writing truth models


def _complete_model(folder: Path, scratch: Path) -> Path:
    """``folder``, or a copy in ``scratch`` with an empty points3D file where it has none (a
    truth model's points are optional; pycolmap's reader wants the file)."""
    for ext in (".bin", ".txt"):
        if (folder / f"cameras{ext}").is_file() and (folder / f"images{ext}").is_file():
            if (folder / f"points3D{ext}").is_file():
                return folder
            for name in ("cameras", "images", "rigs", "frames"):
                if (folder / f"{name}{ext}").is_file():
                    shutil.copyfile(folder / f"{name}{ext}", scratch / f"{name}{ext}")
            if ext == ".bin":
                (scratch / "points3D.bin").write_bytes(b"\0" * 8)
            else:
                (scratch / "points3D.txt").write_text("")
            return scratch
    raise ConfigError([f"{folder}: not a COLMAP model of true cameras (no cameras.txt and images.txt, nor "
                       f"cameras.bin and images.bin)"])


def read_truth(folder: Path, units: str = "m") -> TruthCameras:
    """The calibrated cameras of a COLMAP model folder (text or binary; points optional) in
    ``units`` (m, cm or mm); ConfigError when it is not one (read first in a child process:
    a damaged model can abort COLMAP's reader). Read once while its files are unchanged (a
    cell asks for it for known intrinsics and again for the measurement)."""
    folder = Path(folder)
    if units not in UNITS:
        raise ConfigError([f"truth units {units!r}: expected one of {', '.join(UNITS)}"])
    if not folder.is_dir():
        raise ConfigError([f"{folder}: no such folder (a COLMAP model of the true cameras)"])
    stamp = tuple(sorted((p.name, st.st_size, st.st_mtime_ns) for p in folder.iterdir()
                         if p.is_file() and (st := p.stat())))
    return _read_truth(str(folder.resolve()), units, stamp)


@functools.lru_cache(maxsize=8)
def _read_truth(folder_name: str, units: str, stamp: tuple) -> TruthCameras:
    import pycolmap

    from .measure import _probe_model

    folder = Path(folder_name)
    with tempfile.TemporaryDirectory(prefix="harness-truth-") as tmp:
        model = _complete_model(folder, Path(tmp))
        _probe_model(model)
        try:
            rec = pycolmap.Reconstruction(str(model))
        except Exception as exc:
            raise ConfigError([f"{folder}: not a readable COLMAP model: {type(exc).__name__}: {exc}"]) from None
    images = sorted((im for im in rec.images.values() if im.has_pose), key=lambda im: im.name)
    if len(images) < 3:
        raise ConfigError([f"{folder}: {len(images)} posed images; a truth model needs at least 3"])
    names = [im.name.replace("\\", "/").rsplit("/", 1)[-1] for im in images]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ConfigError([f"{folder}: image name {repeated[0]} appears more than once"])
    R = np.stack([np.asarray(im.cam_from_world().rotation.matrix(), float) for im in images])
    t = np.stack([np.asarray(im.cam_from_world().translation, float) for im in images])
    if not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise ConfigError([f"{folder}: a pose is not finite"])
    cams = []
    for im in images:
        cam = rec.cameras[im.camera_id]
        cams.append((cam.model.name, int(cam.width), int(cam.height), tuple(float(p) for p in cam.params)))
    return TruthCameras(tuple(names), R, t, tuple(cams), UNITS[units])


def write_truth_model(folder: Path, names, R, t, cameras) -> Path:
    """A COLMAP text model of true cameras (no points): image ``names[k]`` seen by camera
    ``cameras[k] = (model, width, height, params)`` at pose ``R[k], t[k]`` (cam_from_world).
    Identical cameras are written once."""
    import pycolmap

    rec = pycolmap.Reconstruction()
    ids: dict[tuple, int] = {}
    for k, (name, cam) in enumerate(zip(names, cameras), start=1):
        key = (cam[0], int(cam[1]), int(cam[2]), tuple(float(p) for p in cam[3]))
        if key not in ids:
            ids[key] = len(ids) + 1
            rec.add_camera_with_trivial_rig(pycolmap.Camera(model=key[0], width=key[1], height=key[2],
                                                            params=list(key[3]), camera_id=ids[key]))
        image = pycolmap.Image(name=str(name), camera_id=ids[key], image_id=k)
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(pycolmap.Rotation3d(np.asarray(R[k - 1], float)),
                                                                 np.asarray(t[k - 1], float)))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rec.write_text(str(folder))
    return folder


def write_scan(path: Path, xyz: np.ndarray) -> Path:
    """A reference scan as a binary little-endian PLY of float32 x, y, z (no faces)."""
    xyz = np.ascontiguousarray(np.asarray(xyz, "<f4").reshape(-1, 3))
    header = (f"ply\nformat binary_little_endian 1.0\ncomment reference scan written by harness\n"
              f"element vertex {len(xyz)}\nproperty float x\nproperty float y\nproperty float z\nend_header\n")
    from .integrity import atomic_write_bytes

    atomic_write_bytes(Path(path), header.encode("ascii") + xyz.tobytes())
    return Path(path)


def read_middlebury(par_file: Path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """``(names, K, R, t)`` of a Middlebury ``*_par.txt``: a count, then one line per image,
    ``name k11 .. k33 r11 .. r33 t1 t2 t3`` with ``P = K [R | t]``. ConfigError naming the line."""
    from .userfiles import read_bounded

    par_file = Path(par_file)
    lines = [ln.split() for ln in read_bounded(par_file, 16 * 2**20, "a Middlebury _par.txt").decode(
        "utf-8", "replace").splitlines() if ln.strip()]
    if not lines or len(lines[0]) != 1 or not lines[0][0].isdigit():
        raise ConfigError([f"{par_file}: line 1: expected the number of images"])
    n = int(lines[0][0])
    if len(lines) - 1 != n:
        raise ConfigError([f"{par_file}: says {n} images, lists {len(lines) - 1}"])
    names, K, R, t = [], [], [], []
    for i, words in enumerate(lines[1:], start=2):
        try:
            values = [float(w) for w in words[1:]]
        except ValueError:
            values = []
        if len(words) != 22 or len(values) != 21 or not all(math.isfinite(v) for v in values):
            raise ConfigError([f"{par_file}: line {i}: expected a name and 21 numbers (K, R row by row, t)"])
        k, r = np.array(values[:9]).reshape(3, 3), np.array(values[9:18]).reshape(3, 3)
        # Printed rotations are orthonormal to their digits (dinoSparseRing's to 1.5e-6): within
        # 1e-4 they are taken as the nearest rotation (by SVD), beyond it refused.
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
            raise ConfigError([f"{par_file}: line {i}: R is not a rotation"])
        u, _, vt = np.linalg.svd(r)
        r = u @ vt
        if abs(k[2, 2] - 1) > 1e-9 or k[1, 0] or k[2, 0] or k[2, 1] or k[0, 0] <= 0 or k[1, 1] <= 0:
            raise ConfigError([f"{par_file}: line {i}: K is not an upper-triangular calibration with k33 = 1"])
        names.append(words[0])
        K.append(k)
        R.append(r)
        t.append(np.array(values[18:]))
    return names, np.stack(K), np.stack(R), np.stack(t)


def import_middlebury(par_file: Path, out: Path, image_size: tuple[int, int] | None = None) -> Path:
    """A Middlebury ``*_par.txt`` as a COLMAP text model of its true cameras in ``out``.

    Each K becomes a PINHOLE camera (a skew other than 0 is refused). Middlebury's pixel
    coordinates have the centre of the top-left pixel at (0, 0), COLMAP's its corner: the
    principal point moves by half a pixel. ``image_size`` (width, height) defaults to that of
    the first photograph beside the file."""
    par_file = Path(par_file)
    names, K, R, t = read_middlebury(par_file)
    if np.any(np.abs(K[:, 0, 1]) > 1e-9):
        raise ConfigError([f"{par_file}: a K has skew; COLMAP's PINHOLE has none"])
    if image_size is None:
        from PIL import Image

        first = par_file.parent / names[0]
        try:
            with Image.open(first) as im:
                image_size = im.size
        except OSError:
            raise ConfigError([f"{first}: the photograph that gives the image size is not readable; "
                               f"give the size"]) from None
    w, h = image_size
    cams = [("PINHOLE", w, h, (k[0, 0], k[1, 1], k[0, 2] + 0.5, k[1, 2] + 0.5)) for k in K]
    return write_truth_model(out, names, R, t, cams)


def scaled_camera(camera: tuple[str, int, int, tuple[float, ...]], width: int, height: int) -> tuple[str, str]:
    """A truth camera for photographs resized to ``width`` x ``height``: ``(model, params)``
    with its pixel parameters (focal lengths, principal point) scaled (COLMAP's pixel origin is
    the top-left corner, so a resize scales them exactly); ValueError for a model harness cannot
    scale or another aspect ratio."""
    model, w, h, params = camera
    if model not in PIXEL_PARAMS:
        raise ValueError(f"camera model {model} cannot be scaled with the photographs")
    sx, sy = width / w, height / h
    if abs(sx - sy) > 0.01 * sx:
        raise ValueError(f"the photographs are {width} x {height}, the true camera {w} x {h}: another shape")
    n = PIXEL_PARAMS[model]
    p = list(params)
    if n == 3:  # f, cx, cy
        p[0], p[1], p[2] = p[0] * sx, p[1] * sx, p[2] * sy
    else:  # fx, fy, cx, cy
        p[0], p[1], p[2], p[3] = p[0] * sx, p[1] * sy, p[2] * sx, p[3] * sy
    return model, ",".join(repr(float(v)) for v in p)
