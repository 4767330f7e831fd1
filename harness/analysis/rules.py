"""The paper's selection rules as pure functions: local peaks of the early statistics, the
inlier/error compromise, the highest-inlier and lowest-error settings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# --------------------------------------------------------------------------------------------
# Pure rules


def local_peaks(values) -> list[int]:
    """Indices of the local maxima of a sequence; NaN entries are skipped over.

    An end point is a peak when it is above its one neighbour; a plateau of equal maxima
    counts once, at its first index; a sequence with one finite value has that one peak.
    """
    y = np.asarray(values, float)
    idx = [i for i in range(len(y)) if math.isfinite(y[i])]
    if not idx:
        return []
    if len(idx) == 1:
        return idx
    finite = y[idx]
    peaks = []
    k = 0
    while k < len(finite):
        j = k
        while j + 1 < len(finite) and finite[j + 1] == finite[k]:
            j += 1  # plateau k..j
        left = finite[k - 1] if k > 0 else -math.inf
        right = finite[j + 1] if j + 1 < len(finite) else -math.inf
        if finite[k] > left and finite[k] > right:
            peaks.append(idx[k])
        k = j + 1
    return peaks


def _unit(values) -> np.ndarray:
    y = np.asarray(values, float)
    ok = np.isfinite(y)
    if not ok.any():
        return np.full_like(y, math.nan)
    lo, hi = np.min(y[ok]), np.max(y[ok])
    return np.where(ok, 0.5 if hi == lo else (y - lo) / (hi - lo if hi > lo else 1.0), math.nan)


@dataclass(frozen=True)
class Compromise:
    """Result of the compromise rule over settings in parameter order."""

    #: Index of the chosen setting, or None when no setting has a finite percent inliers.
    index: int | None
    #: Indices of the local maxima of percent inliers (the candidates).
    peaks: tuple[int, ...]
    #: Imbalance of every setting (NaN where undefined); the chosen peak has the smallest.
    imbalance: tuple[float, ...]


def flat_line(values) -> bool:
    """Whether a statistic is one value at every setting (two or more finite ones, NaNs
    skipped), as percent inliers is along a reconstruction option (the camera model, the
    mapper's) that acts after the first three images are matched."""
    y = np.asarray(values, float)
    y = y[np.isfinite(y)]
    return len(y) > 1 and np.ptp(y) == 0


def compromise(pct_inliers, pct_matched, features) -> Compromise:
    """The paper's rule: the percent-inliers peak that best balances matched % and features.

    No pick (index None, no peaks) on a :func:`flat_line` of percent inliers: it has no peak to
    point at, and taking its first setting would let the sweep's order decide."""
    inl = np.asarray(pct_inliers, float)
    peaks = [] if flat_line(inl) else local_peaks(inl)
    m, f = _unit(pct_matched), _unit(features)
    med_m = float(np.nanmedian(m)) if np.isfinite(m).any() else math.nan
    med_f = float(np.nanmedian(f)) if np.isfinite(f).any() else math.nan
    imbalance = np.abs(m - med_m) + np.abs(f - med_f)
    if not peaks:
        return Compromise(None, (), tuple(float(v) for v in imbalance))
    # NaN imbalance (a statistic missing) ranks after every finite one.
    best = min(peaks, key=lambda i: (imbalance[i] if math.isfinite(imbalance[i]) else math.inf, -inl[i]))
    return Compromise(best, tuple(peaks), tuple(float(v) for v in imbalance))


def highest_inliers(pct_inliers) -> int | None:
    """Index of the global maximum of percent inliers (first one on ties), None if all NaN."""
    y = np.asarray(pct_inliers, float)
    return None if not np.isfinite(y).any() else int(np.nanargmax(y))


def lowest_error(errors, n_failed=None) -> int | None:
    """Index of the setting with the lowest mean |%E|.

    A setting some of whose cells failed is only chosen when every setting had failures: a
    researcher would not pick a preprocessing that loses the reconstruction on some seeds.
    """
    e = np.asarray(errors, float)
    ok = np.isfinite(e)
    if n_failed is not None:
        clean = ok & (np.asarray(n_failed) == 0)
        if clean.any():
            ok = clean
    if not ok.any():
        return None
    return int(np.flatnonzero(ok)[np.argmin(e[ok])])
