"""Camera and rigid-body geometry shared by the renderer and the measurement (pure numpy).

Conventions are COLMAP's: ``cam_from_world`` maps object-frame points into an OpenCV camera
(x right, y down, z forward); pixel (0, 0) is the corner of the top-left pixel, whose centre is
(0.5, 0.5). Distortion is OpenCV's (COLMAP's ``OPENCV`` model) in normalised coordinates:
``x_d = x (1 + k1 r^2 + k2 r^4) + [2 p1 x y + p2 (r^2 + 2 x^2), p1 (r^2 + 2 y^2) + 2 p2 x y]``;
with k2 = p1 = p2 = 0 it is SIMPLE_RADIAL's ``x_d = x (1 + k1 r^2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """A camera with one focal length f, principal point (cx, cy) and OpenCV's distortion
    (k1, k2, p1, p2); COLMAP's SIMPLE_RADIAL where only k1 is set, else its OPENCV model."""

    width: int
    height: int
    f: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0

    @staticmethod
    def from_fov(width: int, height: int, fov_x_deg: float, k1: float = 0.0, k2: float = 0.0,
                 p1: float = 0.0, p2: float = 0.0) -> "Camera":
        f = 0.5 * width / math.tan(math.radians(fov_x_deg) / 2.0)
        return Camera(width, height, f, width / 2.0, height / 2.0, k1, k2, p1, p2)

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        return self.k1, self.k2, self.p1, self.p2

    @property
    def distorted(self) -> bool:
        return any(self.coefficients)

    def colmap(self) -> tuple[str, list[float]]:
        """COLMAP's model and parameters for this camera: SIMPLE_RADIAL where it has only k1,
        else OPENCV (fx = fy = f)."""
        if self.k2 == self.p1 == self.p2 == 0:
            return "SIMPLE_RADIAL", [self.f, self.cx, self.cy, self.k1]
        return "OPENCV", [self.f, self.f, self.cx, self.cy, *self.coefficients]


def rotation_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` of an OpenCV camera at ``eye`` looking at ``target``: ``x_cam = R x + t``."""
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ eye


def _tangential(xy: np.ndarray, r2: np.ndarray, p1: float, p2: float) -> np.ndarray:
    x, y = xy[..., :1], xy[..., 1:2]
    return np.concatenate([2 * p1 * x * y + p2 * (r2 + 2 * x * x), p1 * (r2 + 2 * y * y) + 2 * p2 * x * y],
                          axis=-1)


def distort(xy: np.ndarray, k1: float, k2: float = 0.0, p1: float = 0.0, p2: float = 0.0) -> np.ndarray:
    """Apply OpenCV's distortion (radial k1, k2; tangential p1, p2) to normalised coordinates
    ``(..., 2)``; with k1 alone, SIMPLE_RADIAL's."""
    r2 = np.sum(xy * xy, axis=-1, keepdims=True)
    out = xy * (1.0 + r2 * (k1 + k2 * r2))
    if p1 or p2:
        out = out + _tangential(xy, r2, p1, p2)
    return out


def undistort(xy_d: np.ndarray, k1: float, k2: float = 0.0, p1: float = 0.0, p2: float = 0.0,
              iterations: int = 20) -> np.ndarray:
    """Invert :func:`distort` by fixed-point iteration, as OpenCV's undistortPoints does
    (converges where the distortion is a contraction: |k1| r^2 < 1/3 for k1 alone)."""
    xy_d = np.asarray(xy_d, float)
    xy = np.array(xy_d, float, copy=True)
    for _ in range(iterations):
        r2 = np.sum(xy * xy, axis=-1, keepdims=True)
        shift = _tangential(xy, r2, p1, p2) if (p1 or p2) else 0.0
        xy = (xy_d - shift) / (1.0 + r2 * (k1 + k2 * r2))
    return xy


def project(cam: Camera, R: np.ndarray, t: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates ``(N, 2)`` and depths ``(N,)`` of object-frame points ``X (N, 3)``."""
    Xc = X @ R.T + t
    z = Xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = Xc[:, :2] / z[:, None]
    xy = distort(xy, *cam.coefficients)
    return np.stack([cam.f * xy[:, 0] + cam.cx, cam.f * xy[:, 1] + cam.cy], axis=1), z


def camera_centre(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return -R.T @ t


def rotation_angle_deg(R: np.ndarray) -> float:
    """Angle of the rotation ``R`` in degrees (0 for the identity)."""
    c = (np.trace(R) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


# --------------------------------------------------------------------------------------------
# Similarity transforms


@dataclass(frozen=True)
class Similarity:
    """``y = s R x + t``."""

    s: float
    R: np.ndarray
    t: np.ndarray

    def apply(self, X: np.ndarray) -> np.ndarray:
        return self.s * (np.asarray(X) @ self.R.T) + self.t


def umeyama(src: np.ndarray, dst: np.ndarray) -> Similarity:
    """Least-squares similarity ``dst ~ s R src + t`` (Umeyama 1991). Needs >= 3 points."""
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    if len(src) < 3 or src.shape != dst.shape:
        raise ValueError("umeyama needs two (N, 3) arrays of equal shape with N >= 3")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    var_s = np.sum(a * a) / len(src)
    cov = b.T @ a / len(src)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    s = float(np.trace(np.diag(D) @ S) / var_s) if var_s > 0 else 1.0
    return Similarity(s, R, mu_d - s * R @ mu_s)


def robust_similarity(src: np.ndarray, dst: np.ndarray, iterations: int = 10,
                      k: float = 3.0) -> tuple[Similarity, np.ndarray]:
    """Similarity fit with iterative outlier rejection; returns the fit and the inlier mask.

    Each round refits on the points whose residual is within ``k`` robust standard deviations
    (1.4826 x the median absolute residual) of the previous fit, so a minority of gross
    outliers (mis-triangulated points) cannot pull the alignment.
    """
    mask = np.ones(len(src), bool)
    sim = umeyama(src, dst)
    for _ in range(iterations):
        r = np.linalg.norm(sim.apply(src) - dst, axis=1)
        sigma = 1.4826 * np.median(r[mask])
        new = r <= max(k * sigma, 1e-12 * (1.0 + np.abs(dst).max()))
        if new.sum() < 3 or np.array_equal(new, mask):
            break
        mask = new
        sim = umeyama(src[mask], dst[mask])
    return sim, mask


def trimmed_similarity(src: np.ndarray, dst: np.ndarray, keep: float = 0.75,
                       iterations: int = 50, k: float = 3.0) -> tuple[Similarity, np.ndarray]:
    """Least trimmed squares similarity (Rousseeuw's C-steps): fit on the ``keep`` share of
    points that fit best, refit until that set stops changing; then every point within ``k``
    robust standard deviations of that fit is an inlier, and the fit is redone on them.
    Deterministic, and unlike a 3-sigma rejection after a least-squares fit it finds one gross
    outlier among few points (a camera 5 mm off among eight)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    n = len(src)
    h = max(3, int(math.ceil(keep * n)))
    sim = umeyama(src, dst)
    chosen = None
    for _ in range(iterations):
        r = np.linalg.norm(sim.apply(src) - dst, axis=1)
        best = np.sort(np.argsort(r, kind="stable")[:h])
        if chosen is not None and np.array_equal(best, chosen):
            break
        chosen = best
        sim = umeyama(src[chosen], dst[chosen])
    r = np.linalg.norm(sim.apply(src) - dst, axis=1)
    sigma = 1.4826 * np.median(r[chosen])
    mask = r <= max(k * sigma, 1e-9 * (1.0 + np.abs(dst).max()))
    if mask.sum() >= 3:
        sim = umeyama(src[mask], dst[mask])
    return sim, mask


def first_in_voxel(points: np.ndarray, voxel: float) -> np.ndarray:
    """Indices, ascending, of the first of ``points`` (N x 3) in each cube of side ``voxel``
    (cubes ``floor(p / voxel)``): a voxel grid's thinning that keeps real points, in their order.

    The same as ``np.unique(cells, axis=0, return_index=True)`` (sorted), which compares rows as
    raw bytes and takes seconds for millions of points; here each cube's three indices are packed
    into one integer (exact: their ranges are checked to fit), whose stable sort is far cheaper."""
    pts = np.asarray(points, float).reshape(-1, 3)
    if not len(pts):
        return np.zeros(0, np.int64)
    cells = np.floor(pts / voxel).astype(np.int64)
    low = cells.min(0)
    span = cells.max(0) - low + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0**62:
        key = ((cells[:, 0] - low[0]) * span[1] + (cells[:, 1] - low[1])) * span[2] + (cells[:, 2] - low[2])
        _, first = np.unique(key, return_index=True)  # return_index: a stable sort, the first of each
    else:
        _, first = np.unique(cells, axis=0, return_index=True)
    return np.sort(first)
