"""A lab's own photographs: one revolution of a turntable, measured by the targets in them.

``scene: {type: photos, images: photos/my-rig/, angle_step: 3, targets: my-targets.yaml}``.
The folder holds one revolution in turntable order (sorted by name, numbers compared as
numbers: ``IMG_2`` before ``IMG_10``), one photograph every ``angle_step`` degrees. Nothing is
rendered and there is no ground truth: ``capture.angle_step`` picks every k-th photograph
(any multiple of the folder's step, as a coarser turntable would have taken them), the
preprocessing and reconstruction are a rendered subject's, and the lengths are the targets'
scale bars, each bar's ``length_mm`` the calipers' number.

The folder is checked before any work (:func:`scan`): every file an image of one size, enough
of them for a revolution at the stated step. EXIF focal length, where a photograph has it,
becomes the reconstruction's camera prior (:func:`exif_focal_px`).
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from harness.options import Spec, opt
from harness.subjects.base import Subject, SubjectOptions

#: Files taken as photographs (case-insensitive), here and by the advisor; anything else in
#: the folder is ignored.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
MIN_PHOTOS = 3
#: Capture options that mean something for a photographed subject (the rest describe a render).
CAPTURE_KEYS = ("angle_step",)
#: Scene options every subject has that only describe a render.
RENDER_ONLY_SCENE_KEYS = ("texture_seed", "texture_scale_mm", "turntable_texture", "material", "roughness")
#: The diagonal of a 35 mm film frame, for EXIF's 35 mm-equivalent focal length.
FILM_DIAGONAL_MM = math.hypot(36.0, 24.0)


@dataclass(frozen=True)
class TruthSource:
    """Where a photograph set's ground truth is: a COLMAP model of its calibrated cameras (text
    or binary; points optional) in ``units``, and optionally a reference scan (a PLY in the
    model's frame and units)."""

    model: str
    units: str = "m"
    cloud: str = ""


#: The keys of ``scene.truth``.
TRUTH_KEYS = ("model", "units", "cloud")


@dataclass(frozen=True, kw_only=True)
class PhotosOptions(SubjectOptions):
    """A folder of photographs: one turntable revolution at a known step, a ring at the angles a
    file gives, or a set as it comes (no step, no angles: every photograph, in no order)."""

    type: str = opt("photos", Spec(str, sweep=False))
    #: The folder of photographs (relative to the sweep file; stored absolute).
    images: str = opt("", Spec(str, sweep=False))
    #: Turntable rotation between consecutive photographs of the folder, in degrees: the folder
    #: is then exactly one revolution in name order. Without it (and without ``angles``) the
    #: folder is a set as it comes: every photograph is used, matched exhaustively by default.
    angle_step: float | None = opt(None, Spec(float, lo=0.0, lo_open=True, hi=180.0, sweep=False, optional=True))
    #: A CSV of each photograph's turntable angle (``name,angle_deg``; relative to the sweep
    #: file): an irregular ring with gaps. ``capture.angle_step`` then takes the photograph
    #: nearest each multiple of the step (naming what it skipped); without it, every photograph
    #: in the order of its angle.
    angles: str = opt("", Spec(str, sweep=False), omit_default=True)
    #: Set by harness: whether ``capture.angle_step`` was given and so subsamples ``angles``.
    subsample: bool = opt(False, Spec(bool, sweep=False), omit_default=True)
    #: The set's ground truth, ``{model: DIR, units: m | cm | mm, cloud: FILE}``: the calibrated
    #: cameras as a COLMAP model (matched to the photographs by file name) and optionally a
    #: reference scan. With it every cell records pose errors and the baselines' Eq. 6 (its
    #: mean |%E|), and targets are optional.
    truth: Any = field(default=None, repr=False, metadata={"truth": True, "omit_default": True})

    def content_keys(self) -> dict:
        """The photographs (``[[name, digest], ...]`` in turntable order), the angles file and
        the ground truth's model files and scan by content; an option whose file cannot be read
        keeps its path (the sweep is refused before any cell)."""
        from harness.store.integrity import content_digest, folder_digest

        out: dict = {}
        try:
            if self.images:
                out["images"] = folder_digest(self.images, photo_files(Path(self.images)))
            if self.angles:
                out["angles"] = content_digest(self.angles)
            if self.truth is not None:
                out["truth"] = {"model": folder_digest(self.truth.model), "units": self.truth.units,
                                "cloud": content_digest(self.truth.cloud) if self.truth.cloud else ""}
        except OSError:
            return {}
        return out


def _natural(name: str) -> list:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


def photo_files(folder: Path) -> list[Path]:
    """The folder's image files in turntable order."""
    return sorted((p for p in Path(folder).iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
                  key=lambda p: _natural(p.name))


def revolution(step: float) -> int:
    """Photographs of one revolution at ``step`` degrees."""
    return int(math.floor(360.0 / step + 1e-9))


def scan(folder: str, step: float | None) -> tuple[list[Path], tuple[int, int] | None, list[str]]:
    """``(photographs, their size, problems)``: each file's header read by Pillow, all of one
    size, as many as one revolution at ``step`` degrees. Cheap, as every worker re-reads the
    sweep; the front door decodes every byte once (:meth:`Photos.input_files`)."""
    from PIL import Image, UnidentifiedImageError

    if not folder:
        return [], None, ["images: missing; the folder of photographs (one revolution, in turntable order)"]
    path = Path(folder)
    if not path.is_dir():
        return [], None, [f"images: {folder}: no such folder"]
    files = photo_files(path)
    problems = []
    sizes: dict[tuple[int, int], list[str]] = {}
    for f in files:
        try:
            with warnings.catch_warnings():  # past Pillow's pixel limit: refused, not a warning
                warnings.simplefilter("error", Image.DecompressionBombWarning)
                with Image.open(f) as im:
                    size = im.size
        except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
            problems.append(f"images: {f}: refused as a decompression bomb ({exc}); a photograph is at most "
                            f"{Image.MAX_IMAGE_PIXELS} pixels"[:300])
            continue
        except (OSError, UnidentifiedImageError, SyntaxError, ValueError) as exc:
            problems.append(f"images: {f}: not a readable image ({type(exc).__name__}: {exc})"[:300])
            continue
        sizes.setdefault(size, []).append(f.name)
    if len(sizes) > 1:
        common = max(sizes, key=lambda s: len(sizes[s]))
        for size, names in sizes.items():
            if size != common:
                problems.append(f"images: {path / names[0]}: {size[0]} x {size[1]} px, but {len(sizes[common])} "
                                f"of the photographs are {common[0]} x {common[1]}; a revolution is taken with "
                                f"one camera at one size" + (f" ({len(names) - 1} more like it)" if len(names) > 1 else ""))
    if len(files) < MIN_PHOTOS:
        problems.append(f"images: {folder}: {len(files)} photograph(s) ({', '.join(IMAGE_SUFFIXES)}); a "
                        f"reconstruction needs at least {MIN_PHOTOS}")
    elif step is not None and len(files) != revolution(step):
        problems.append(f"images: {folder}: {len(files)} photographs, but one revolution at {step:g} degrees is "
                        f"{revolution(step)}; give the folder's angle_step, or one photograph per step")
    size = next(iter(sizes)) if len(sizes) == 1 else None
    return files, size, problems


#: A focal length prior is believed only within this range of the image diagonal (0.1x is a
#: fisheye's 160-degree view, 10x a 6-degree telephoto); EXIF outside it is a wrong tag.
FOCAL_RANGE_DIAGONALS = (0.1, 10.0)


def _exif_focal_px(path: Path, width: int, height: int) -> float | None:
    """The focal length in pixels that a photograph's EXIF implies, as written (None: no tag)."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            exif = im.getexif()
            ifd = exif.get_ifd(0x8769)
    except (OSError, ValueError, SyntaxError):
        return None
    try:
        f35 = ifd.get(41989)  # FocalLengthIn35mmFilm
        if f35:
            return float(f35) * math.hypot(width, height) / FILM_DIAGONAL_MM
        f_mm, res, unit = ifd.get(37386), ifd.get(41486), ifd.get(41488, 2)  # FocalLength, FocalPlaneXResolution
        if f_mm and res and unit in (2, 3, 4):
            per_mm = float(res) / {2: 25.4, 3: 10.0, 4: 1.0}[unit]
            return float(f_mm) * per_mm
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):  # 0/0 rationals, strings
        return math.nan
    return None


def focal_prior_problem(focal_px: float, width: int, height: int) -> str | None:
    """Why ``focal_px`` cannot be a camera prior for a ``width`` x ``height`` image (None: it
    can): not a finite number, or outside :data:`FOCAL_RANGE_DIAGONALS` of the diagonal."""
    diagonal = math.hypot(width, height)
    lo, hi = FOCAL_RANGE_DIAGONALS
    if not math.isfinite(focal_px):
        return "is not a number"
    if not lo * diagonal <= focal_px <= hi * diagonal:
        return (f"is {focal_px:.6g} px, outside {lo:g}-{hi:g} x the image diagonal ({diagonal:.0f} px: "
                f"{lo * diagonal:.0f}-{hi * diagonal:.0f} px)")
    return None


def exif_focal(path: Path, width: int, height: int) -> tuple[float | None, str]:
    """``(focal length in pixels, note)`` from a photograph's EXIF: the prior, or None with a
    note saying why a tag was ignored (empty when there is no tag).

    From the 35 mm-equivalent focal length (scaled by the diagonals of the frame and the
    image), else from the focal length and the focal plane's resolution; a value that is not a
    positive number within :data:`FOCAL_RANGE_DIAGONALS` of the diagonal is ignored.
    """
    focal = _exif_focal_px(path, width, height)
    if focal is None:
        return None, ""
    why = focal_prior_problem(focal, width, height)
    if why:
        return None, f"EXIF focal length of {Path(path).name} {why}; ignored (COLMAP's default prior used)"
    return focal, ""


def exif_focal_px(path: Path, width: int, height: int) -> float | None:
    """The focal length in pixels from a photograph's EXIF, or None (no tag, or an absurd one:
    see :func:`exif_focal`)."""
    return exif_focal(path, width, height)[0]


class Photos(Subject):
    """Photographs of a lab's own rig; measured by the scale bars of the targets in them."""

    name = "photos"
    Options = PhotosOptions
    parts = ("photo",)
    references = ()
    rendered = False
    #: Options naming files, resolved against the sweep file's folder.
    path_options = ("images", "angles")

    @classmethod
    def check(cls, options: PhotosOptions) -> list[tuple[str, str]]:
        out = []
        if options.angle_step is not None and options.angles:
            out.append(("scene.angles", "give the folder's angle_step or an angles file, not both"))
        files, _, problems = scan(options.images, options.angle_step)
        out += [("scene." + p.split(":", 1)[0], p.split(":", 1)[1].strip()) for p in problems]
        if options.angles and not problems:
            try:
                read_angles(Path(options.angles), files)
            except ValueError as exc:
                out.append(("scene.angles", str(exc)))
        if options.truth is not None and not problems:
            out += truth_problems(options.truth, files)
        return out

    @classmethod
    def input_files(cls, options: PhotosOptions) -> list[Path]:
        return photo_files(Path(options.images)) if options.images and Path(options.images).is_dir() else []

    def diagonal_mm(self) -> float:
        return math.nan

    def known_lengths(self) -> dict[str, float]:
        return {}

    def measure(self, points, known, reference) -> dict:
        return {"mean_abs_pct_error": math.nan, "reference_length": "", "measure_notes": ""}


def read_angles(path: Path, files: list[Path]) -> dict[str, float]:
    """Each photograph's turntable angle from a CSV of ``name,angle_deg`` (a header line is
    allowed; angles in degrees, any real number, taken modulo 360); ValueError naming the line
    when a row is malformed, names no photograph of the folder, repeats one, or a photograph has
    no angle."""
    from harness.errors import ConfigError
    from harness.userfiles import read_bounded

    try:
        text = read_bounded(path, 16 * 2**20, "an angles file (CSV: name,angle_deg)").decode("utf-8")
    except ConfigError as exc:
        raise ValueError(exc.problems[0]) from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text") from None
    names = {f.name for f in files}
    out: dict[str, float] = {}
    for i, line in enumerate(text.splitlines(), start=1):
        cells = [c.strip() for c in line.split(",")]
        if not line.strip() or (i == 1 and cells[-1:] and cells[-1].lower().startswith("angle")):
            continue
        try:
            if len(cells) != 2:
                raise ValueError
            angle = float(cells[1])
            if not math.isfinite(angle):
                raise ValueError
        except ValueError:
            raise ValueError(f"{path}: line {i}: expected name,angle_deg (a photograph and a number)") from None
        if cells[0] not in names:
            raise ValueError(f"{path}: line {i}: {cells[0]!r} is not a photograph of the folder")
        if cells[0] in out:
            raise ValueError(f"{path}: line {i}: {cells[0]!r} is given twice")
        out[cells[0]] = angle % 360.0
    missing = sorted(names - set(out), key=_natural)
    if missing:
        raise ValueError(f"{path}: no angle for {len(missing)} photograph(s), e.g. {missing[0]}")
    return out


def truth_problems(truth: TruthSource, files: list[Path]) -> list[tuple[str, str]]:
    """Why ``truth`` cannot be the ground truth of the photographs ``files`` (empty when it can):
    an unreadable model, or photographs it has no camera for."""
    from harness.errors import ConfigError
    from harness.truth.cameras import read_truth

    try:
        cams = read_truth(Path(truth.model), truth.units)
    except ConfigError as exc:
        return [("scene.truth.model", p) for p in exc.problems]
    known = set(cams.names)
    missing = [f.name for f in files if f.name not in known]
    out = []
    if missing:
        out.append(("scene.truth.model", f"{truth.model}: has no camera for {len(missing)} of the {len(files)} "
                                         f"photographs, e.g. {missing[0]} (its images are matched by file name; "
                                         f"it has {', '.join(sorted(known)[:3])} ...)"))
    if truth.cloud:  # parsed now, so a damaged scan is refused before any work, not in every cell
        from harness.store.ply import read_ply

        try:
            read_ply(Path(truth.cloud))
        except ValueError as exc:
            out.append(("scene.truth.cloud", str(exc)))
    return out


def choose(options: PhotosOptions, capture_step: float) -> tuple[list[tuple[float, Path]], list[str]]:
    """The photographs a capture takes, each with its angle (NaN: a set as it comes), and the
    names of those it skipped:

    * a folder with ``angle_step``: every k-th photograph of one revolution (:func:`select`);
    * with ``angles``: in the order of their angles; with ``subsample``, for each multiple of
      ``capture_step`` from the first photograph's angle the nearest photograph within half a
      step (a gap takes none; a photograph is never taken twice);
    * otherwise every photograph, in name order.
    """
    files = photo_files(Path(options.images))
    if options.angle_step is not None:
        chosen = select(files, options.angle_step, capture_step)
        taken = {p for _, p in chosen}
        return chosen, [f.name for f in files if f not in taken]
    if not options.angles:
        return [(math.nan, f) for f in files], []
    angles = read_angles(Path(options.angles), files)
    ring = sorted(files, key=lambda f: (angles[f.name], _natural(f.name)))
    if not options.subsample:
        return [(angles[f.name], f) for f in ring], []
    start = angles[ring[0].name]
    chosen, used = [], set()
    for k in range(revolution(capture_step)):
        target = (start + k * capture_step) % 360.0
        gap = {f: abs((angles[f.name] - target + 180.0) % 360.0 - 180.0) for f in ring if f not in used}
        best = min(gap, key=lambda f: (gap[f], _natural(f.name)), default=None)
        if best is not None and gap[best] <= capture_step / 2 + 1e-9:
            used.add(best)
            chosen.append((angles[best.name], best))
    return chosen, [f.name for f in ring if f not in used]


def step_problems(folder_step: float, steps: list[float]) -> list[str]:
    """Capture angle steps that are not whole multiples of the folder's."""
    out = []
    for s in steps:
        k = s / folder_step
        if abs(k - round(k)) > 1e-6 or round(k) < 1:
            out.append(f"{s:g} degrees is not a multiple of the folder's {folder_step:g}-degree step "
                       f"(a coarser turntable step takes every k-th photograph)")
    return out


def select(files: list[Path], folder_step: float, capture_step: float) -> list[tuple[float, Path]]:
    """The photographs a ``capture_step`` revolution takes: every k-th, with its angle."""
    k = int(round(capture_step / folder_step))
    return [(round(i * folder_step, 6), f) for i, f in enumerate(files) if i % k == 0][:revolution(capture_step)]


#: Pillow's modes of more than 8 bits a sample, which ``convert("RGB")`` would clip to white.
HIGH_DEPTH_MODES = ("I;16", "I;16L", "I;16B", "I;16N", "I", "F")


def to_8bit(samples: np.ndarray) -> np.ndarray:
    """A high-depth grey image as 8-bit with its dynamic range: 16-bit (and 32-bit integers
    within 16 bits) keep their high byte, as libpng's and OpenCV's 8-bit reads and COLMAP do;
    float samples in [0, 1] scale by 255, larger ones by their maximum. ValueError for what
    has no such reading (negative or non-finite samples, integers beyond 16 bits)."""
    a = np.asarray(samples)
    if a.dtype.kind == "f":
        if not np.isfinite(a).all() or a.min() < 0:
            raise ValueError("a float photograph with negative or non-finite samples")
        top = max(1.0, float(a.max()))
        return np.round(a.astype(np.float64) * (255.0 / top)).astype(np.uint8)
    if a.dtype.kind in "iu":
        if a.size and (a.min() < 0 or a.max() > 65535):
            raise ValueError("an integer photograph with samples beyond 16 bits; save it as 8- or 16-bit")
        return (a.astype(np.uint32) >> 8).astype(np.uint8)
    raise ValueError(f"a photograph of {a.dtype} samples")


def to_png(path: Path) -> np.ndarray:
    """A photograph as an 8-bit BGR array, its pixels as recorded (an EXIF orientation tag is
    not applied, as COLMAP does not). 16-bit and float grey images keep their dynamic range
    (:func:`to_8bit`); Pillow reads 16-bit colour as 8-bit itself."""
    from PIL import Image

    with Image.open(path) as im:
        if im.mode in HIGH_DEPTH_MODES:
            grey = to_8bit(np.asarray(im))
            return np.repeat(grey[..., None], 3, axis=2)
        return np.asarray(im.convert("RGB"))[..., ::-1].copy()
