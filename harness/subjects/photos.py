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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..options import Spec, opt
from .base import Subject, SubjectOptions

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


@dataclass(frozen=True, kw_only=True)
class PhotosOptions(SubjectOptions):
    """A folder of photographs of one turntable revolution."""

    type: str = opt("photos", Spec(str, sweep=False))
    #: The folder of photographs (relative to the sweep file; stored absolute).
    images: str = opt("", Spec(str, sweep=False))
    #: Turntable rotation between consecutive photographs of the folder, in degrees.
    angle_step: float | None = opt(None, Spec(float, lo=0.0, lo_open=True, hi=180.0, sweep=False, optional=True))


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
            with Image.open(f) as im:
                size = im.size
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


def exif_focal_px(path: Path, width: int, height: int) -> float | None:
    """The focal length in pixels from a photograph's EXIF, or None.

    From the 35 mm-equivalent focal length (scaled by the diagonals of the frame and the
    image), else from the focal length and the focal plane's resolution.
    """
    from PIL import Image

    try:
        with Image.open(path) as im:
            exif = im.getexif()
            ifd = exif.get_ifd(0x8769)
    except (OSError, ValueError, SyntaxError):
        return None
    f35 = ifd.get(41989)  # FocalLengthIn35mmFilm
    if f35:
        return float(f35) * math.hypot(width, height) / FILM_DIAGONAL_MM
    f_mm, res, unit = ifd.get(37386), ifd.get(41486), ifd.get(41488, 2)  # FocalLength, FocalPlaneXResolution
    if f_mm and res and unit in (2, 3, 4):
        per_mm = float(res) / {2: 25.4, 3: 10.0, 4: 1.0}[unit]
        return float(f_mm) * per_mm
    return None


class Photos(Subject):
    """Photographs of a lab's own rig; measured by the scale bars of the targets in them."""

    name = "photos"
    Options = PhotosOptions
    parts = ("photo",)
    references = ()
    rendered = False
    #: Options naming files, resolved against the sweep file's folder.
    path_options = ("images",)

    @classmethod
    def check(cls, options: PhotosOptions) -> list[tuple[str, str]]:
        out = []
        if options.angle_step is None:
            out.append(("scene.angle_step", "missing; the turntable's rotation between the folder's photographs, "
                                            "in degrees"))
        _, _, problems = scan(options.images, options.angle_step)
        out += [("scene." + p.split(":", 1)[0], p.split(":", 1)[1].strip()) for p in problems]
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


def to_png(path: Path) -> np.ndarray:
    """A photograph as an 8-bit BGR array, its pixels as recorded (an EXIF orientation tag is
    not applied, as COLMAP does not)."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))[..., ::-1].copy()
