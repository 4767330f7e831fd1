"""What the assistant sees in a frame: poor-condition indicators (blur, clipping, exposure,
uneven light, depth of field) as pure functions of a grayscale image, and the matcher that
counts a frame's matches against the last keyframe.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

#: Matching runs on a copy at most this wide (the paper's app matched a live preview).
LIVE_WIDTH = 640
MAX_FEATURES = 2000
#: Lowe's ratio test at COLMAP's SiftMatchingOptions.max_ratio default.
RATIO_TEST = 0.8

#: Blurred: variance of the Laplacian under this fraction of the running median of recent frames.
BLUR_FRACTION = 0.6
#: Over-exposed: more than OVER_FRACTION of pixels at or above OVER_LEVEL (of 255); under-exposed:
#: more than UNDER_FRACTION at or below UNDER_LEVEL, or a mean luminance under DARK_FRACTION of the
#: running median's (the exposure dropped).
OVER_LEVEL, OVER_FRACTION = 250, 0.02
UNDER_LEVEL, UNDER_FRACTION = 5, 0.02
DARK_FRACTION = 0.7
#: Uneven illumination: the subject region's tile means spread (10th to 90th percentile) by more
#: than this fraction of their median.
UNEVEN_LIMIT = 1.0
#: Shallow depth of field: under this fraction of the subject's tiles sharp (a tile is sharp when
#: its high-frequency share is at least SHARP_RELATIVE of the sharpest tiles').
DOF_LIMIT = 0.5
SHARP_RELATIVE = 0.35


# --------------------------------------------------------------------------------------------
# Poor-condition indicators: pure functions of a grayscale uint8 image


def blur_score(gray: np.ndarray) -> float:
    """Variance of the Laplacian over the image's variance: high for sharp detail, low after
    motion blur or defocus, and unchanged by exposure (both scale with the gain squared). 0 for
    a flat image."""
    g = gray.astype(np.float64)
    var = g.var()
    return float(cv2.Laplacian(g, cv2.CV_64F).var() / var) if var > 0 else 0.0


def clipped_fractions(gray: np.ndarray) -> tuple[float, float]:
    """Fractions of pixels clipped to white (>= OVER_LEVEL) and to black (<= UNDER_LEVEL)."""
    n = gray.size
    return float((gray >= OVER_LEVEL).sum() / n), float((gray <= UNDER_LEVEL).sum() / n)


def _tiles(gray: np.ndarray, grid: int) -> list[np.ndarray]:
    h, w = gray.shape
    ys, xs = np.linspace(0, h, grid + 1).astype(int), np.linspace(0, w, grid + 1).astype(int)
    return [gray[ys[i]:ys[i + 1], xs[j]:xs[j + 1]] for i in range(grid) for j in range(grid)]


def subject_tiles(gray: np.ndarray, grid: int = 8) -> np.ndarray:
    """Which tiles of a ``grid`` x ``grid`` split show the subject: those with texture (a standard
    deviation of at least 4 grey levels and a fifth of the 90th percentile tile's, so a defocused
    part still counts), not the plain backdrop."""
    stds = np.array([t.astype(np.float64).std() for t in _tiles(gray, grid)])
    return stds >= max(4.0, 0.2 * np.percentile(stds, 90))


def illumination_unevenness(gray: np.ndarray, grid: int = 8, subject: np.ndarray | None = None) -> float:
    """Spread of the subject tiles' mean luminance: (90th - 10th percentile) / median. 0 for an
    evenly lit subject; NaN when no tile shows one. ``subject``: :func:`subject_tiles`, if known."""
    sel = subject_tiles(gray, grid) if subject is None else subject
    means = np.array([t.astype(np.float64).mean() for t in _tiles(gray, grid)])[sel]
    if len(means) < 2 or np.median(means) <= 0:
        return math.nan
    p10, p50, p90 = np.percentile(means, [10, 50, 90])
    return float((p90 - p10) / p50)


def sharp_fraction(gray: np.ndarray, grid: int = 8, subject: np.ndarray | None = None) -> float:
    """Fraction of the subject's tiles that are sharp: a tile's :func:`blur_score` (its
    high-frequency share) at least SHARP_RELATIVE of the 90th percentile's. Near 1 when the whole
    subject is in focus; NaN when no tile shows a subject. ``subject``: as for the unevenness."""
    sel = subject_tiles(gray, grid) if subject is None else subject
    if sel.sum() < 2:
        return math.nan
    share = np.array([blur_score(t) for t, s in zip(_tiles(gray, grid), sel) if s])
    return float((share >= SHARP_RELATIVE * np.percentile(share, 90)).mean())


# --------------------------------------------------------------------------------------------
# Matching


class Matcher:
    """SIFT features and ratio-test matches with a mutual check, on a live-size copy."""

    def __init__(self, max_features: int = MAX_FEATURES):
        self.sift = cv2.SIFT_create(nfeatures=max_features)
        self.bf = cv2.BFMatcher(cv2.NORM_L2)

    def features(self, gray: np.ndarray):
        kp, desc = self.sift.detectAndCompute(gray, None)
        pts = np.array([k.pt for k in kp], np.float32).reshape(-1, 2)
        return pts, desc

    def match(self, a, b) -> np.ndarray:
        """``(N, 2)`` indices of mutual ratio-test matches between feature sets ``a`` and ``b``:
        each of ``a``'s descriptors to its two nearest in ``b`` (exact, L2), kept when the nearest
        passes the ratio test and, matched back, is nearest to that same descriptor of ``a``."""
        (_, da), (_, db) = a, b
        if da is None or db is None or len(da) < 2 or len(db) < 2:
            return np.zeros((0, 2), int)
        ab = self.bf.knnMatch(da, db, k=2)
        cand = np.array([(m[0].queryIdx, m[0].trainIdx) for m in ab
                         if len(m) == 2 and m[0].distance < RATIO_TEST * m[1].distance], int).reshape(-1, 2)
        if not len(cand):
            return cand
        # The mutual check needs the way back only for the candidates' targets, not all of b.
        targets = np.unique(cand[:, 1])
        back = self.bf.match(db[targets], da)
        nearest = dict(zip(targets.tolist(), (m.trainIdx for m in back)))
        return cand[[nearest[t] == q for q, t in cand]]

def geometric_inliers(a, b, matches: np.ndarray) -> int:
    """Fundamental-matrix RANSAC inliers (1 px) among ``matches``."""
    if len(matches) < 8:
        return 0
    pa, pb = a[0][matches[:, 0]], b[0][matches[:, 1]]
    _, mask = cv2.findFundamentalMat(pa, pb, cv2.FM_RANSAC, 1.0, 0.999)
    return int(mask.sum()) if mask is not None else 0
