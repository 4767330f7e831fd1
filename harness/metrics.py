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


# --------------------------------------------------------------------------------------------
# VDI/VDE 2634 Part 2 figures: flatness, sphere form and size, sphere spacing

#: VDI/VDE 2634-2 lets up to 0.3 % of the measured points be left out of a form figure (the
#: ones farthest from the fitted feature), so a few stray points do not decide it.
VDI_EXCLUDE = 0.003


def _keep_nearest(residuals: np.ndarray, exclude: float) -> np.ndarray:
    """Mask of the points left after dropping the ``floor(exclude * N)`` largest |residuals|."""
    n = len(residuals)
    drop = int(math.floor(exclude * n + 1e-9))
    keep = np.ones(n, bool)
    if drop:
        keep[np.argsort(-np.abs(residuals), kind="stable")[:drop]] = False
    return keep


def plane_residuals(points: np.ndarray) -> np.ndarray:
    """Signed distances of ``points (N, 3)`` from their least-squares (Gaussian) plane."""
    points = np.asarray(points, float)
    if len(points) < 3:
        raise ValueError(f"a plane needs at least 3 points, got {len(points)}")
    c = points.mean(0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    return (points - c) @ vt[-1]


def flatness(points: np.ndarray, exclude: float = VDI_EXCLUDE) -> tuple[float, float]:
    """Flatness measurement error of a measured plane, VDI/VDE 2634-2: the range (max - min)
    of the signed distances from the least-squares plane, and their RMS, after leaving out the
    ``exclude`` share of points farthest from it (the plane is refitted without them). Units are
    the points'. A perfect plane gives (0, 0); a flat plateau of height h over a centred part of
    a plane gives range h."""
    points = np.asarray(points, float)
    r = plane_residuals(points)
    keep = _keep_nearest(r, exclude)
    if not keep.all():
        r = plane_residuals(points[keep])
    return float(r.max() - r.min()), float(np.sqrt(np.mean(r ** 2)))


def fit_sphere(points: np.ndarray, iterations: int = 50) -> tuple[np.ndarray, float]:
    """Least-squares (geometric) sphere through ``points (N, 3)``: ``(centre, radius)``.

    Started from the algebraic fit ``|x|^2 = 2 c.x + (r^2 - |c|^2)`` (linear), then Gauss-Newton
    on the radial residuals ``|x - c| - r``, which is what the standard's form and size errors
    are defined on.
    """
    P = np.asarray(points, float)
    if len(P) < 4:
        raise ValueError(f"a sphere needs at least 4 points, got {len(P)}")
    A = np.concatenate([2 * P, np.ones((len(P), 1))], axis=1)
    sol, *_ = np.linalg.lstsq(A, (P ** 2).sum(1), rcond=None)
    c = sol[:3]
    r = math.sqrt(max(sol[3] + c @ c, 0.0))
    for _ in range(iterations):
        diff = P - c
        dist = np.linalg.norm(diff, axis=1)
        dist[dist == 0] = 1e-300
        res = dist - r
        J = np.concatenate([-diff / dist[:, None], -np.ones((len(P), 1))], axis=1)
        step, *_ = np.linalg.lstsq(J, -res, rcond=None)
        c, r = c + step[:3], r + step[3]
        if np.linalg.norm(step) <= 1e-13 * max(1.0, abs(r)):
            break
    return c, float(abs(r))


def sphere_probing(points: np.ndarray, diameter: float, exclude: float = VDI_EXCLUDE) -> dict[str, float]:
    """Probing errors of a measured sphere of calibrated ``diameter``, VDI/VDE 2634-2:
    ``form`` (P_F: range of the radial distances from the least-squares sphere, after leaving
    out the ``exclude`` share farthest from it) and ``size`` (P_S: fitted diameter minus the
    calibrated one, on all points), with the fitted ``centre`` and ``diameter``."""
    points = np.asarray(points, float)
    c, r = fit_sphere(points)
    radial = np.linalg.norm(points - c, axis=1) - r
    keep = _keep_nearest(radial, exclude)
    if not keep.all():
        c_k, r_k = fit_sphere(points[keep])
        radial = np.linalg.norm(points[keep] - c_k, axis=1) - r_k
    return {"form": float(radial.max() - radial.min()), "size": 2 * r - float(diameter),
            "diameter": 2 * r, "centre": c}


def sphere_spacing_error(centre_a: np.ndarray, centre_b: np.ndarray, calibrated: float) -> float:
    """Sphere spacing error SD, VDI/VDE 2634-2: measured minus calibrated centre distance."""
    return float(np.linalg.norm(np.asarray(centre_a, float) - np.asarray(centre_b, float)) - calibrated)
