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
    ``plain``: constant 0.5.
    """
    if kind == "plain":
        return np.full(shape, 0.5, np.float32)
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
