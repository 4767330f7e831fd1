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

from harness.errors import ConfigError

#: Millimetres per unit of a truth model.
UNITS = {"m": 1000.0, "cm": 10.0, "mm": 1.0}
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

    from harness.store.colmap import probe_model

    folder = Path(folder_name)
    with tempfile.TemporaryDirectory(prefix="harness-truth-") as tmp:
        model = _complete_model(folder, Path(tmp))
        probe_model(model)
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
    from harness.store.integrity import atomic_write_bytes

    atomic_write_bytes(Path(path), header.encode("ascii") + xyz.tobytes())
    return Path(path)


def read_middlebury(par_file: Path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """``(names, K, R, t)`` of a Middlebury ``*_par.txt``: a count, then one line per image,
    ``name k11 .. k33 r11 .. r33 t1 t2 t3`` with ``P = K [R | t]``. ConfigError naming the line."""
    from harness.userfiles import read_bounded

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


def truth_reconstruction(truth: TruthCameras, rename: dict[str, str] | None = None):
    """The true cameras as a pycolmap Reconstruction (no points), each image named by
    ``rename`` (truth name -> the model's) where it has one, for COLMAP's own comparison."""
    import pycolmap

    rename = rename or {}
    rec = pycolmap.Reconstruction()
    ids: dict[tuple, int] = {}
    for k, name in enumerate(truth.names, start=1):
        model, width, height, params = truth.cameras[k - 1]
        key = (model, width, height, tuple(params))
        if key not in ids:
            ids[key] = len(ids) + 1
            rec.add_camera_with_trivial_rig(pycolmap.Camera(model=model, width=width, height=height,
                                                            params=list(params), camera_id=ids[key]))
        rec.add_image_with_trivial_frame(pycolmap.Image(name=rename.get(name, name), camera_id=ids[key], image_id=k),
                                         pycolmap.Rigid3d(pycolmap.Rotation3d(truth.R[k - 1]), truth.t[k - 1]))
    return rec
