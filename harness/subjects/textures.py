"""Procedural surface patterns shared by subjects and the turntable.

Each is a pure function of its arguments and the generator it is handed, so a scene's textures
are reproducible from its ``texture_seed``.
"""

from __future__ import annotations

import cv2
import numpy as np


def pattern(kind: str, shape: tuple[int, int], px_per_mm: float, scale_mm: float,
            rng: np.random.Generator) -> np.ndarray:
    """A texture pattern in [0, 1] of ``shape`` (rows, cols).

    ``speckle``: blobs of about ``scale_mm`` (thresholded smoothed noise, soft edges) as used for
    digital image correlation; ``noise``: band-limited noise with octaves from ``scale_mm`` up.
    ``plain``: constant 0.5. ``printed``: a 3D print's plain filament colour, its faint print
    defects only, ``scale_mm`` its layer height (see :func:`printed`; its layer lines are
    relief, :func:`printed_normals`).
    """
    if kind == "plain":
        return np.full(shape, 0.5, np.float32)
    if kind == "printed":
        return printed(shape, px_per_mm, scale_mm, rng)
    sigma = max(0.5, 0.35 * scale_mm * px_per_mm)
    if kind == "speckle":
        field = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)
        field /= field.std() + 1e-12
        edge = 0.15  # soft edge width, in units of the field's standard deviation
        return np.clip(0.5 + field / (2 * edge), 0.0, 1.0)
    if kind == "noise":
        out = np.zeros(shape, np.float32)
        for octave in range(4):
            g = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0),
                                 sigma * 2 ** octave)
            out += (g / (g.std() + 1e-12)) * 0.6 ** octave
        out = (out - out.min()) / (out.max() - out.min() + 1e-12)
        return out
    raise ValueError(f"unknown texture {kind!r}")


def albedo_map(p: np.ndarray, mean: float, contrast: float, tint) -> np.ndarray:
    """Linear RGB albedo ``(H, W, 3) float32`` of a pattern ``p`` in [0, 1]: ``mean`` modulated by
    ``contrast`` peak to peak, tinted, kept under 0.98."""
    a = mean * (1.0 - contrast / 2.0 + contrast * p)
    rgb = np.clip(a[..., None] * np.asarray(tint, np.float32), 0.0, 0.98)
    return rgb.astype(np.float32)


#: A print's layer lines: the bead's relief as a fraction of the layer height, and the spread of
#: the layer heights (z wobble, under-extrusion).
LAYER_RELIEF, LAYER_JITTER = 0.15, 0.08
#: Print defects on a face: blobs (zits, stringing) per square millimetre and their albedo swing;
#: the filament's slow colour variation (peak to peak).
DEFECTS_PER_MM2, DEFECT_SWING, COLOUR_SWING = 0.01, 0.25, 0.04


def printed(shape: tuple[int, int], px_per_mm: float, layer_mm: float, rng: np.random.Generator) -> np.ndarray:
    """The albedo pattern of a 3D-printed face, in [0, 1] about 0.5: one filament colour with a
    slow variation of a few percent and sparse blobs a few tenths of a millimetre across, darker
    or lighter; what a printed part shows beside its layer lines."""
    h, w = shape
    slow = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), max(1.0, 4.0 * px_per_mm))
    out = 0.5 + COLOUR_SWING / 2 * slow / (np.abs(slow).max() + 1e-12)
    n = rng.poisson(DEFECTS_PER_MM2 * h * w / px_per_mm ** 2)
    blobs = np.zeros(shape, np.float32)
    rows, cols = rng.integers(0, h, n), rng.integers(0, w, n)
    blobs[rows, cols] = rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 1.0, n)
    sigma = max(0.5, 1.5 * layer_mm * px_per_mm)
    blobs = cv2.GaussianBlur(blobs, (0, 0), sigma) * (2 * np.pi * sigma ** 2)  # each peaks near its swing
    return np.clip(out + DEFECT_SWING * blobs, 0.0, 1.0).astype(np.float32)


def printed_normals(shape: tuple[int, int], px_per_mm: float, layer_mm: float, rng: np.random.Generator,
                    raster: bool = False) -> np.ndarray:
    """Tangent-space normals ``(H, W, 3)`` in [0, 1] (Mitsuba's ``normalmap``: (n + 1) / 2) of a
    printed face's relief: layer lines along the rows (a side wall: one bead per layer, the
    layers ``layer_mm`` high give or take ``LAYER_JITTER``), or with ``raster`` the top's
    diagonal infill lines, two layer heights apart (the extrusion width). Each bead is a
    sinusoidal ridge ``LAYER_RELIEF`` of its width high."""
    h, w = shape
    if raster:
        rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
        along = (rows + cols) / np.sqrt(2.0) / px_per_mm  # mm across the diagonal lines
        period = 2.0 * layer_mm
        phase = 2 * np.pi * along / period
        slope = -LAYER_RELIEF * np.pi * np.sin(phase)  # d(height)/d(across), height = relief/2 cos
        dh_drow = dh_dcol = slope / np.sqrt(2.0)
    else:
        n_layers = int(np.ceil(h / (layer_mm * px_per_mm))) + 2
        heights = layer_mm * np.clip(1.0 + LAYER_JITTER * rng.standard_normal(n_layers), 0.5, 1.5)
        edges = np.concatenate([[0.0], np.cumsum(heights)])
        z = (np.arange(h) + 0.5) / px_per_mm
        k = np.clip(np.searchsorted(edges, z, side="right") - 1, 0, n_layers - 1)
        phase = 2 * np.pi * (z - edges[k]) / heights[k]
        dh_drow = np.broadcast_to((-LAYER_RELIEF * np.pi * np.sin(phase))[:, None], (h, w))
        dh_dcol = np.zeros((h, w))
    n = np.stack([-dh_dcol, -dh_drow, np.ones((h, w))], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return ((n + 1.0) / 2.0).astype(np.float32)
