"""Pure metric functions: the paper's Eq. 6, its scaled form, robust planes and their corners.

No I/O, no pipeline: each is tested on hand-worked numbers (tests/test_metrics.py), and the
subjects' measurements (:mod:`harness.subjects`) are built from them.
"""

from __future__ import annotations

import math

import numpy as np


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
