"""What the data can conclude along one axis, beyond "the lowest error": which settings are
indistinguishable from the best, how large a difference the trials could have detected, how
many trials would resolve the best two, whether an ordered axis trends, and what a rule's pick
costs (regret) against a pick at random. Pure functions of a trials x settings error matrix
(rows: the seeds, or a lab's repeated trials; columns: the settings in axis order), each tested
on hand-worked numbers in tests/analysis/test_resolve.py.

Paired tests throughout: each trial measures every setting (the same photographs or renders
preprocessed differently), so a trial is a block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The significance level of every test here, and the power the detectable difference is for.
ALPHA = 0.05
POWER = 0.80


def holm(p_values) -> list[float]:
    """Holm's step-down adjustment of ``p_values`` (family-wise error at the level compared
    against), NaN kept as NaN."""
    p = np.asarray(p_values, float)
    out = np.full(len(p), math.nan)
    ok = np.flatnonzero(np.isfinite(p))
    order = ok[np.argsort(p[ok], kind="stable")]
    m, running = len(order), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


def paired_worse_p(diffs) -> float:
    """One-sided paired t-test p-value that the mean of ``diffs`` (a setting's error minus the
    best's, per trial) is above zero; NaN below 2 trials; 0 or 1 for a constant nonzero
    difference, NaN for all zeros."""
    from scipy.stats import t

    d = np.asarray([x for x in diffs if math.isfinite(x)], float)
    n = len(d)
    if n < 2:
        return math.nan
    sd = d.std(ddof=1)
    if sd == 0:
        return math.nan if d.mean() == 0 else (0.0 if d.mean() > 0 else 1.0)
    return float(t.sf(d.mean() / (sd / math.sqrt(n)), n - 1))


@dataclass(frozen=True)
class Equivalence:
    """Settings not shown worse than the best (lowest mean) by a paired one-sided t-test against
    it over the trials, Holm-corrected across the settings compared."""

    best: int
    members: tuple[int, ...]  # the best included
    adjusted_p: tuple[float, ...]  # per setting (NaN for the best and where untestable)


def equivalence_set(errors: np.ndarray, alpha: float = ALPHA) -> Equivalence | None:
    """:class:`Equivalence` over the settings (columns) of ``errors`` measured on every trial
    (rows); None without a setting measured on 2 trials."""
    e = np.asarray(errors, float)
    usable = [j for j in range(e.shape[1]) if np.isfinite(e[:, j]).all()] if e.ndim == 2 and len(e) >= 2 else []
    if not usable:
        return None
    best = min(usable, key=lambda j: (e[:, j].mean(), j))
    raw = [paired_worse_p(e[:, j] - e[:, best]) if j != best and j in usable else math.nan for j in range(e.shape[1])]
    adj = holm(raw)
    members = tuple(j for j in usable if j == best or not adj[j] < alpha)
    return Equivalence(best, members, tuple(adj))


def paired_power(delta: float, sd: float, n: int, alpha: float = ALPHA) -> float:
    """Power of the two-sided paired t-test at level ``alpha`` with ``n`` trials to detect a
    true mean difference ``delta`` when the paired differences have sd ``sd`` (noncentral t)."""
    from scipy.stats import nct, t

    if n < 2 or sd <= 0:
        return math.nan
    df, nc = n - 1, delta / (sd / math.sqrt(n))
    if abs(nc) > 40:  # past where the noncentral t's tails stay computable: certain detection
        return 1.0
    crit = t.ppf(1 - alpha / 2, df)
    upper, lower = float(nct.sf(crit, df, nc)), float(nct.cdf(-crit, df, nc))
    # One degree of freedom: SciPy's noncentral t returns NaN for a far tail, which is 0 there.
    return (upper if math.isfinite(upper) else 0.0) + (lower if math.isfinite(lower) else 0.0)


def detectable_difference(sd: float, n: int, power: float = POWER, alpha: float = ALPHA) -> float:
    """The smallest true mean difference the paired t-test detects with ``power`` at ``n``
    trials and paired sd ``sd`` (NaN below 2 trials or with no scatter)."""
    from scipy.optimize import brentq

    if n < 2 or not sd > 0:
        return math.nan
    hi = sd
    while paired_power(hi, sd, n, alpha) < power:
        hi *= 2
    return float(brentq(lambda d: paired_power(d, sd, n, alpha) - power, 0.0, hi, xtol=1e-10 * sd))


def trials_needed(delta: float, sd: float, power: float = POWER, alpha: float = ALPHA, most: int = 10_000) -> int | None:
    """The fewest trials at which the paired t-test detects ``delta`` with ``power`` (None: more
    than ``most``, or no difference to detect)."""
    if not (delta != 0 and math.isfinite(delta) and sd > 0):
        return None
    n = 2
    while n <= most:
        if paired_power(abs(delta), sd, n, alpha) >= power:
            return n
        n = n + 1 if n < 64 else int(n * 1.25)
    return None


@dataclass(frozen=True)
class Resolution:
    """How well the trials resolve the best setting from the runner-up (the next lowest mean)."""

    runner_up: int | None
    difference: float  # runner-up's mean error minus the best's
    sd: float  # sd over the trials of their paired difference
    detectable: float  # the smallest difference the current trials detect at 80 % power
    trials_needed: int | None  # to detect the observed difference at 80 % power
    trials: int


def resolution(errors: np.ndarray, eq: Equivalence) -> Resolution:
    e = np.asarray(errors, float)
    usable = [j for j in range(e.shape[1]) if np.isfinite(e[:, j]).all()]
    others = sorted((j for j in usable if j != eq.best), key=lambda j: (e[:, j].mean(), j))
    n = len(e)
    if not others:
        return Resolution(None, math.nan, math.nan, math.nan, None, n)
    r = others[0]
    d = e[:, r] - e[:, eq.best]
    sd = float(d.std(ddof=1)) if n > 1 else math.nan
    if sd <= 1e-9 * max(1.0, float(np.abs(e[:, eq.best]).mean())):
        sd = 0.0  # rounding, not scatter: the same difference on every trial
    return Resolution(r, float(d.mean()), sd, detectable_difference(sd, n), trials_needed(float(d.mean()), sd), n)


def page_trend(errors: np.ndarray) -> tuple[float, float] | None:
    """Page's L test for an ordered axis (columns in the axis's order): ``(L, p)`` for a
    monotone trend of the error along it in either direction (the smaller of the two one-sided
    p-values, doubled); None below 2 trials or 3 settings."""
    from scipy.stats import page_trend_test

    e = np.asarray(errors, float)
    if e.ndim != 2 or len(e) < 2 or e.shape[1] < 3 or not np.isfinite(e).all():
        return None
    up = page_trend_test(e, method="exact" if e.shape[1] <= 8 and len(e) <= 5 else "auto")
    down = page_trend_test(e[:, ::-1], method="exact" if e.shape[1] <= 8 and len(e) <= 5 else "auto")
    p = min(1.0, 2 * min(up.pvalue, down.pvalue))
    return float(up.statistic if up.pvalue <= down.pvalue else down.statistic), float(p)


@dataclass(frozen=True)
class Regret:
    """What a rule's picks cost: the pick's error minus the trial's best, averaged over the
    trials, with a 95 % t-interval; beside it a random pick's expected regret."""

    mean: float
    low: float
    high: float
    random: float
    in_equivalence: int  # trials whose pick is in the equivalence set
    trials: int
    failed: int = 0  # of those, trials whose pick failed (charged the trial's worst that did not)


def regret(errors: np.ndarray, picks: list[int | None], members: tuple[int, ...] = (),
           failed: np.ndarray | None = None) -> Regret | None:
    """:class:`Regret` of ``picks`` (one setting per trial, None where the rule made none).

    ``errors`` may hold NaN: where ``failed`` (same shape) is true the cell ran and failed, and a
    pick of it costs as much as the worst setting of that trial that did not fail (a researcher who
    followed the rule lost the reconstruction; the pooled evaluation,
    :func:`harness.analysis.predictors.score`, charges it the same); any other NaN is a cell not run
    (a race dropped it), which says nothing of the pick, so that trial is left out. A trial's best,
    and a random pick's expected regret, are over the settings that did not fail."""
    from scipy.stats import t

    e = np.asarray(errors, float)
    bad = np.zeros(e.shape, bool) if failed is None else np.asarray(failed, bool)
    own, rand, hits, lost = [], [], 0, 0
    for row, row_bad, pick in zip(e, bad, picks):
        fin = row[np.isfinite(row)]
        if pick is None or not len(fin):
            continue
        measured = math.isfinite(row[pick])
        if not (measured or row_bad[pick]):
            continue  # not run on this trial: says nothing of the pick
        lost += not measured
        own.append((row[pick] if measured else fin.max()) - fin.min())
        rand.append(float(np.mean(fin - fin.min())))
        hits += pick in members
    if not own:
        return None
    n, m = len(own), float(np.mean(own))
    half = float(t.ppf(0.975, n - 1) * np.std(own, ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return Regret(m, m - half, m + half, float(np.mean(rand)), hits, n, lost)
