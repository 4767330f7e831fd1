"""Statistical tests the findings rest on: Spearman's rank correlation, Friedman's test by
permutation, and Wilson's interval for an agreement rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def spearman(x, y) -> tuple[float, float, int]:
    """Spearman rank correlation ``(rho, two-sided p, n)`` over pairs where both are finite.

    NaN for rho and p with fewer than 3 pairs or a constant variable.
    """
    from scipy.stats import spearmanr

    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    n = int(ok.sum())
    if n < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return math.nan, math.nan, n
    res = spearmanr(x[ok], y[ok])
    return float(res.statistic), float(res.pvalue), n


#: Exact enumeration of the Friedman permutation distribution up to this many arrangements;
#: beyond it, this many seeded random ones (Monte Carlo).
FRIEDMAN_EXACT_MAX = 200_000
FRIEDMAN_DRAWS = 20_000


@dataclass(frozen=True)
class SettingEffect:
    """Whether a swept setting changes the error beyond the seeds' own scatter: Friedman's test
    with the settings as treatments and the seeds as blocks (each seed's photographs are the
    same for every preprocessing setting, so a seed is a block), its p-value by permutation."""

    #: Friedman's chi-square statistic (tie-corrected, as scipy.stats.friedmanchisquare).
    statistic: float
    #: Probability under "the setting does not matter" of a statistic at least this large.
    p_value: float
    #: "exact" (every arrangement of ranks within the seeds) or "monte carlo".
    method: str
    #: Arrangements the p-value was counted over.
    permutations: int
    n_settings: int
    n_seeds: int


def friedman_permutation(errors, draws: int = FRIEDMAN_DRAWS, seed: int = 0) -> SettingEffect | None:
    """Friedman's test of an ``(n seeds, k settings)`` table of errors, with a permutation
    p-value: under the null hypothesis the ranks within each seed are exchangeable, so the
    statistic is recomputed for every arrangement of ranks (the first seed's held fixed, since
    relabelling the settings leaves it unchanged), exactly when there are at most
    FRIEDMAN_EXACT_MAX arrangements, otherwise for ``draws`` seeded random ones (p = (1 + hits)
    / (1 + draws), never 0). The chi-square approximation scipy uses is poor at 3 seeds, which
    is what a sweep has. None with fewer than 2 seeds or 3 settings, or a NaN in the table."""
    import itertools

    from scipy.stats import rankdata

    x = np.asarray(errors, float)
    if x.ndim != 2 or x.shape[0] < 2 or x.shape[1] < 3 or not np.isfinite(x).all():
        return None
    n, k = x.shape
    r = rankdata(x, axis=1)  # average ranks within each seed
    ties = sum(float(np.sum(c ** 3 - c)) for c in (np.unique(row, return_counts=True)[1] for row in x))
    correction = 1.0 - ties / (n * (k ** 3 - k))
    if correction <= 0:  # every seed ranks all settings equal: nothing to test
        return None

    def q(rank_sums):
        return (12.0 / (n * k * (k + 1)) * np.sum(rank_sums ** 2, axis=-1) - 3.0 * n * (k + 1)) / correction

    observed = float(q(r.sum(axis=0)))
    tol = 1e-9 * max(1.0, abs(observed))
    arrangements = math.factorial(k) ** (n - 1)
    if arrangements <= FRIEDMAN_EXACT_MAX:
        perms = np.array(list(itertools.permutations(range(k))))
        total = np.broadcast_to(r[0], (1, k)).copy()
        for row in r[1:]:
            total = (total[:, None, :] + row[perms][None, :, :]).reshape(-1, k)
        stats = q(total)
        p = float(np.mean(stats >= observed - tol))
        return SettingEffect(observed, p, "exact", len(stats), k, n)
    rng = np.random.default_rng(seed)
    total = np.broadcast_to(r[0], (draws, k)).copy()
    for row in r[1:]:
        total += row[np.argsort(rng.random((draws, k)), axis=1)]
    hits = int(np.sum(q(total) >= observed - tol))
    return SettingEffect(observed, (1 + hits) / (1 + draws), "monte carlo", draws, k, n)


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (95 % by default): unlike the normal
    approximation it stays inside [0, 1] and is not empty at 0 or n agreements. NaNs for n = 0.
    SciPy's (``binomtest(k, n).proportion_ci(method="wilson")``; the formula harness had agreed
    with it to 2e-16 for every k of every n below 60)."""
    from scipy.stats import binomtest

    if n <= 0:
        return math.nan, math.nan
    if not 0 <= k <= n:
        raise ValueError(f"{k} successes of {n} trials")
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)
