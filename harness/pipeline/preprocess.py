"""Image preprocessing operations: pure ``ndarray -> ndarray`` functions registered by name.

Every operation accepts a grayscale (H, W) or colour (H, W, 3) image of dtype uint8, uint16 or
float32/float64 with values in [0, 1], and returns an image of the same dtype (and, except for
``resize``, the same shape). Integer outputs are rounded and clipped to the dtype's range; float
outputs are clipped to [0, 1]. A sweep file refers to an operation by its registered name and
passes its parameters by keyword; :func:`apply_chain` runs a list of them in the order written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

from harness.options import Spec, odd_positive, signed_odd


@dataclass(frozen=True)
class Param(Spec):
    """One parameter of an operation, as a sweep file gives it: how it is checked (a Spec), its
    default or whether it is required, and how to describe it."""

    default: Any = None
    required: bool = False
    doc: str = ""

    def accepted_text(self) -> str:
        return self.doc or self.kind.__name__


@dataclass(frozen=True)
class Op:
    name: str
    func: Callable[..., np.ndarray]
    params: dict[str, Param]


OPS: dict[str, Op] = {}


def register(name: str, **params: Param):
    """Register ``func`` under ``name`` so sweep files can use it with ``params``."""

    def deco(func):
        OPS[name] = Op(name, func, params)
        return func

    return deco


# --------------------------------------------------------------------------------------------
# dtype handling: work in float32 [0, 1] internally, hand back the caller's dtype.


def _check_image(image: np.ndarray) -> None:
    if not isinstance(image, np.ndarray) or image.ndim not in (2, 3) or (
        image.ndim == 3 and image.shape[2] not in (1, 3)
    ):
        raise ValueError(f"expected an (H, W) or (H, W, 3) image, got shape {getattr(image, 'shape', None)}")
    if image.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        raise ValueError(f"unsupported image dtype {image.dtype}; use uint8, uint16, float32 or float64")


def _to_float(image: np.ndarray) -> np.ndarray:
    if image.dtype == np.uint8:
        return image.astype(np.float32) / 255.0
    if image.dtype == np.uint16:
        return image.astype(np.float32) / 65535.0
    return image.astype(np.float32)


def _from_float(result: np.ndarray, dtype: np.dtype) -> np.ndarray:
    result = np.clip(result, 0.0, 1.0)
    if dtype == np.uint8:
        return np.rint(result * 255.0).astype(np.uint8)
    if dtype == np.uint16:
        return np.rint(result * 65535.0).astype(np.uint16)
    return result.astype(dtype)


def _restore_shape(result: np.ndarray, like: np.ndarray) -> np.ndarray:
    # OpenCV drops a trailing singleton channel; put it back so shape is preserved.
    if like.ndim == 3 and result.ndim == 2:
        return result[..., None]
    return result


# --------------------------------------------------------------------------------------------
# The operations


@register(
    "resize",
    factor=Param(float, required=True, lo=0.01, hi=1.0, doc="a number in [0.01, 1]"),
)
def resize(image: np.ndarray, *, factor: float) -> np.ndarray:
    """Downsample by ``factor`` in each dimension with area interpolation.

    Output shape is ``(round(H * factor), round(W * factor))`` (at least 1 x 1), same dtype.
    ``factor = 1`` returns an unchanged copy.
    """
    _check_image(image)
    if not 0.0 < factor <= 1.0:
        raise ValueError(f"resize factor must be in (0, 1], got {factor}")
    if factor == 1.0:
        return image.copy()
    h, w = image.shape[:2]
    size = (max(1, round(w * factor)), max(1, round(h * factor)))
    out = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    return _restore_shape(out, image)


def _check_kernel(kernel: int) -> None:
    if int(kernel) != kernel or kernel < 1 or kernel % 2 == 0:
        raise ValueError(f"kernel size must be an odd integer >= 1, got {kernel}")


def _blur(x: np.ndarray, kernel: int) -> np.ndarray:
    # sigma = 0 lets OpenCV derive sigma from the kernel size: 0.3 * ((k - 1) / 2 - 1) + 0.8.
    return _restore_shape(cv2.GaussianBlur(x, (kernel, kernel), 0, borderType=cv2.BORDER_REFLECT_101), x)


@register("gaussian_blur", kernel=Param(int, required=True, check=odd_positive, hi=255, doc="an odd integer in [1, 255]"))
def gaussian_blur(image: np.ndarray, *, kernel: int) -> np.ndarray:
    """Low-pass filter: Gaussian blur with a ``kernel x kernel`` window (k = 1 is the identity).

    Sigma follows OpenCV's rule for the kernel size, ``0.3 ((k - 1) / 2 - 1) + 0.8``.
    Same shape and dtype as the input.
    """
    _check_image(image)
    _check_kernel(kernel)
    if kernel == 1:
        return image.copy()
    return _from_float(_blur(_to_float(image), kernel), image.dtype)


@register("high_pass", kernel=Param(int, required=True, check=odd_positive, hi=255, doc="an odd integer in [1, 255]"))
def high_pass(image: np.ndarray, *, kernel: int) -> np.ndarray:
    """High-pass sharpening: ``I + (I - G_k * I) = 2 I - G_k * I``.

    The image plus its residual against the same ``k x k`` Gaussian blur as
    :func:`gaussian_blur` (unsharp masking with amount 1), so k = 1 is the identity and larger k
    boosts coarser detail. Same shape and dtype; values are clipped to the dtype's range.
    """
    _check_image(image)
    _check_kernel(kernel)
    if kernel == 1:
        return image.copy()
    x = _to_float(image)
    return _from_float(2.0 * x - _blur(x, kernel), image.dtype)


@register(
    "convolution",
    kernel=Param(int, required=True, check=signed_odd, lo=-255, hi=255,
                 doc="an odd integer in [-255, 255]: -k blurs (low pass), +k sharpens (high pass), +-1 is the identity"),
)
def convolution(image: np.ndarray, *, kernel: int) -> np.ndarray:
    """The paper's single low-pass-to-high-pass axis as one signed kernel size.

    ``kernel = -k`` is :func:`gaussian_blur` with k, ``+k`` is :func:`high_pass` with k, and
    ``+-1`` is the identity, so a sweep ``[-9, -7, ..., -3, 1, 3, ..., 9]`` runs from most
    blurred to most sharpened.
    """
    if int(kernel) != kernel or kernel % 2 == 0:
        raise ValueError(f"signed kernel size must be an odd integer, got {kernel}")
    if kernel < 0:
        return gaussian_blur(image, kernel=-kernel)
    return high_pass(image, kernel=kernel)


@register(
    "clahe",
    clip_limit=Param(float, required=True, lo=0.0, hi=1000.0, doc="a number in [0, 1000] (0: no CLAHE)"),
    tile_grid=Param(int, default=8, lo=1, hi=256, doc="an integer >= 1"),
)
def clahe(image: np.ndarray, *, clip_limit: float, tile_grid: int = 8) -> np.ndarray:
    """Contrast-limited adaptive histogram equalisation (OpenCV), ``tile_grid x tile_grid`` tiles.

    Colour images are equalised on CIE L* (Lab lightness) only, so hues do not shift; gray
    images directly. ``clip_limit`` is OpenCV's: the histogram clip height relative to a flat
    histogram. Equalisation runs at 8 bits for uint8 input and 16 bits otherwise. Same shape
    and dtype as the input.

    ``clip_limit=0`` returns the image unchanged: the no-CLAHE baseline of a clip-limit sweep,
    at the end of the axis where the equalisation fades out. (OpenCV itself would read 0 as
    no clipping at all, i.e. plain adaptive equalisation, the opposite extreme.)
    """
    _check_image(image)
    if not clip_limit >= 0:
        raise ValueError(f"CLAHE clip limit must be >= 0, got {clip_limit}")
    if clip_limit == 0:
        return image.copy()
    if int(tile_grid) != tile_grid or tile_grid < 1:
        raise ValueError(f"CLAHE tile grid must be an integer >= 1, got {tile_grid}")
    op = cv2.createCLAHE(clipLimit=float(clip_limit), tileGridSize=(int(tile_grid), int(tile_grid)))
    colour = image.ndim == 3 and image.shape[2] == 3
    if image.dtype == np.uint8:
        if not colour:
            return _restore_shape(op.apply(image.reshape(image.shape[:2])), image)
        lab = cv2.cvtColor(image, cv2.COLOR_RGB2LAB)
        lab[..., 0] = op.apply(np.ascontiguousarray(lab[..., 0]))
        return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB)
    x = _to_float(image)
    if not colour:
        l16 = np.rint(np.clip(x.reshape(x.shape[:2]), 0, 1) * 65535).astype(np.uint16)
        return _restore_shape(_from_float(op.apply(l16) / 65535.0, image.dtype), image)
    lab = cv2.cvtColor(np.clip(x, 0, 1), cv2.COLOR_RGB2LAB)  # float: L in [0, 100]
    l16 = np.rint(lab[..., 0] / 100.0 * 65535).astype(np.uint16)
    lab[..., 0] = op.apply(l16).astype(np.float32) / 65535.0 * 100.0
    return _from_float(cv2.cvtColor(lab, cv2.COLOR_LAB2RGB), image.dtype)


# --------------------------------------------------------------------------------------------


def apply_chain(image: np.ndarray, steps) -> np.ndarray:
    """Apply ``steps`` (objects with ``op`` and ``kwargs()``) in order."""
    for step in steps:
        image = OPS[step.op].func(image, **step.kwargs())
    return image


def describe_steps(steps) -> str:
    """A chain as the table writes it: ``resize(factor=0.9) > clahe(clip_limit=1.0, tile_grid=8)``."""
    return " > ".join(s.op + "(" + ", ".join(f"{k}={v}" for k, v in s.params) + ")" for s in steps) or "none"


def preprocess_file(src: Path, dst: Path, steps) -> Path:
    """Apply ``steps`` to one image file and write the result to ``dst`` (atomically).

    The image is read as 8-bit RGB (the chain sees RGB channel order) and written as PNG.
    """
    bgr = cv2.imread(str(src), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"cannot read image {src}")
    rgb = apply_chain(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), steps)
    from harness.store.integrity import write_image

    tmp = dst.with_suffix(".tmp.png")
    write_image(tmp, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    tmp.replace(dst)
    return dst


def preprocess_folder(src: Path, dst: Path, steps) -> list[Path]:
    """Apply ``steps`` to every PNG in ``src``, writing same-named PNGs to ``dst``.

    Returns the written paths in name order. Images are read and written as 8-bit RGB.
    """
    dst.mkdir(parents=True, exist_ok=True)
    return [preprocess_file(path, dst / path.name, steps) for path in sorted(src.glob("*.png"))]
