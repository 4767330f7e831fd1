"""Analysis of a results table: the lowest-error setting, the early-inlier peaks, the paper's
compromise rule, and rank correlations between early statistics and the length error.

The paper (Sec. IV.B) claims that, for every parameter, one of the peaks of the first three
images' percent inliers "corresponds to a quantitative compromise between the percentage of
matched features and the mean extracted features", and that this peak sits at the setting with
the lowest reconstruction error. :func:`compromise` makes that rule exact so it can be tested:

1. candidates are the local maxima of percent inliers along the swept parameter
   (:func:`local_peaks`; end points count, plateaus count once);
2. percent matched and mean features are each scaled to [0, 1] over all settings (min-max);
3. a candidate's *imbalance* is its distance from the median setting on both scales,
   ``|m - median(m)| + |f - median(f)|``; the candidate with the smallest imbalance wins, ties
   going to the higher percent inliers.

The paper's own wording for the advisor ("the highest percentage of inlying matches and a mean
or median value for the mean extracted features and percentage of matched features") is this
rule with the median. :func:`highest_inliers` is the plain global maximum, reported beside it.

Everything here is a pure function of tables (and :func:`load_results` reads a results
folder); :mod:`harness.report` writes the report from them, with :mod:`harness.plot`'s figures.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .config import ConfigError, Grid
from .layout import GRID_FILE, SWEEP_FILE, TABLE_FILE

#: Early statistics of the first three images, as the paper's Figs 5, 6, 8, 9, 12 and 13 plot.
EARLY = ("first3_features", "first3_putative", "first3_inliers", "first3_pct_matched", "first3_pct_inliers")
ERROR = "mean_abs_pct_error"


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


# --------------------------------------------------------------------------------------------
# Results folders


@dataclass(frozen=True)
class AxisInfo:
    """A swept parameter as the table shows it."""

    path: str  # key path in the sweep file, e.g. preprocess[0].clip_limit
    column: str  # its column in results.csv
    values: tuple  # in sweep order

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)


@dataclass(frozen=True)
class Results:
    """A results folder: its table, the sweep that made it and the swept axes."""

    directory: Path
    table: pd.DataFrame
    sweep: Grid  # the sweep's name, seeds, axes and zip groups
    axes: tuple[AxisInfo, ...]
    #: The points the table's measurement columns hold: "sparse" or "dense" (POINTS).
    points: str = "sparse"


def value_key(v):
    """Hashable, comparable form of an axis value (lists from JSON/CSV become tuples)."""
    if isinstance(v, list):
        return tuple(value_key(x) for x in v)
    if isinstance(v, str) and v.startswith("["):
        try:
            return value_key(json.loads(v))
        except json.JSONDecodeError:
            return v
    return v


def value_label(v) -> str:
    v = value_key(v)
    if isinstance(v, tuple):
        return "x".join(str(x) for x in v)
    if isinstance(v, float) and v.is_integer():
        return str(int(v)) if abs(v) >= 1 or v == 0 else str(v)
    return str(v)


#: Columns every results table has; a file without them was not written by `harness sweep`.
TABLE_COLUMNS = ("cell_id", "seed", "status", "failure_stage", "failure_reason")


def read_table(table_file: Path) -> pd.DataFrame:
    """``results.csv`` as a DataFrame; ConfigError when it is empty, not a table, lacks the
    harness's columns or repeats a cell (a table harness wrote has one row per cell)."""
    try:
        table = pd.read_csv(table_file)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise ConfigError([f"{table_file}: not a results table ({' '.join(str(exc).split())[:120]})"]) from None
    missing = [c for c in TABLE_COLUMNS if c not in table.columns]
    if missing:
        raise ConfigError([f"{table_file}: not a results table written by `harness sweep` (no column "
                           f"{', '.join(missing)})"])
    if table.empty:
        raise ConfigError([f"{table_file}: has no rows; run the sweep first"])
    repeated = table["cell_id"][table["cell_id"].duplicated()].unique()
    if len(repeated):
        raise ConfigError([f"{table_file}: {len(repeated)} cell(s) appear more than once (e.g. {repeated[0]}); a "
                           f"table harness wrote has one row per cell; rerun the sweep to rewrite it"])
    bad = sorted(set(table["status"].astype(str)) - {"ok", "failed"})
    if bad:
        raise ConfigError([f"{table_file}: unknown status {', '.join(bad)}; expected ok or failed"])
    return table


#: What a measurement may have been made on: the sparse SfM points, or the dense stage's cloud.
POINTS = ("sparse", "dense")


def on_dense_points(table: pd.DataFrame, source: str = "") -> pd.DataFrame:
    """The table with the dense measurement in the sparse one's columns (``dense_X`` -> ``X``:
    the error, lengths, %E, flatness, sphere figures, point errors, points per part, notes), so
    every finding, figure and report ranks by the dense cloud. ConfigError when the sweep did
    not run the dense stage."""
    dense = [c for c in table.columns if c.startswith("dense_") and c != "dense_points"]
    if f"dense_{ERROR}" not in table.columns:
        raise ConfigError([f"{source or 'the table'}: no dense measurement (no dense_{ERROR} column); "
                           f"a sweep measures on dense points with `dense: true`"])
    out = table.copy()
    for c in dense:
        out[c[len("dense_"):]] = table[c]
    return out


def read_grid(directory: Path) -> Grid:
    """The grid of the sweep that wrote results folder ``directory``: its ``grid.json``, or for
    a folder written before there was one, its saved ``sweep.yaml`` parsed with built-in
    subjects only. Nothing the folder names is imported (its sweep may name a module: the folder
    may be someone else's). ConfigError when neither is readable."""
    from .config import Limits, load_sweep
    from .userfiles import read_bounded
    from .subjects import builtin_only

    directory = Path(directory)
    grid_file, sweep_file = directory / GRID_FILE, directory / SWEEP_FILE
    if grid_file.exists():
        raw = read_bounded(grid_file, 16 * 2**20, "a sweep's grid")
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise ConfigError([f"{grid_file}: not JSON; rerun `harness sweep` to rewrite it"]) from None
        return Grid.from_json(data, str(grid_file))
    if not sweep_file.is_file():
        raise ConfigError([f"{sweep_file}: not found; is {directory} a results folder written by `harness sweep`?"])
    # The saved sweep ran already, perhaps with raised limits: read it without them.
    with builtin_only(str(sweep_file)):
        return load_sweep(sweep_file, limits=Limits(max_cells=10**9, max_views=10**9)).grid


def load_results(directory: Path, points: str = "sparse") -> Results:
    """Read ``results.csv`` and the grid saved beside it (:func:`read_grid`; ConfigError when
    either is missing or is not what `harness sweep` writes). ``points="dense"``: analyse the
    measurement on the dense cloud (see :func:`on_dense_points`) instead of the sparse points."""
    from .results import axis_column

    directory = Path(directory)
    table_file = directory / TABLE_FILE
    if not directory.is_dir():
        raise ConfigError([f"{directory}: no such results folder"])
    if not table_file.is_file():
        raise ConfigError([f"{table_file}: not found; is {directory} a results folder written by `harness sweep`?"])
    sweep = read_grid(directory)
    table = read_table(table_file)
    if points not in POINTS:
        raise ConfigError([f"--points {points!r}: expected one of {', '.join(POINTS)}"])
    if points == "dense":
        table = on_dense_points(table, str(table_file))
    zipped_with: dict[str, list[str]] = {}
    for group in sweep.zip:
        for path in group:
            zipped_with[path] = [p for p in group if p != path]
    axes, seen = [], set()
    by_path = {a.path: a for a in sweep.axes}
    for axis in sweep.axes:
        if axis.path in seen:
            continue
        others = zipped_with.get(axis.path, [])
        seen.update([axis.path, *others])
        col = axis_column(axis.path)
        for c in [col] + [axis_column(p) for p in others]:
            if c in table.columns:
                table[c] = table[c].map(value_key)
        if not others:
            axes.append(AxisInfo(axis.path, col, tuple(value_key(v) for v in axis.values)))
            continue
        # A zip group is one axis whose values are the zipped combinations ("1 | 0.7 | 1.5"):
        # its first parameter alone may repeat (Table I: kernel 1, 3, 3).
        paths = [axis.path, *others]
        cols = [axis_column(p) for p in paths]
        combined = " | ".join(cols)

        def combo(values):
            return " | ".join(value_label(v) for v in values)

        if all(c in table.columns for c in cols):
            table[combined] = [combo(r) for r in table[cols].itertuples(index=False)]
        values = tuple(combo(vs) for vs in zip(*[by_path[p].values for p in paths]))
        axes.append(AxisInfo(" | ".join(paths), combined, values))
    return Results(directory, table, sweep, tuple(axes), points)


def groups(results: Results, axis: AxisInfo) -> list[tuple[dict, pd.DataFrame]]:
    """Subtables of the cells that differ only in ``axis`` (one per combination of the others)."""
    others = [a for a in results.axes if a is not axis and a.column in results.table.columns]
    if not others:
        return [({}, results.table)]
    out = []
    for key, sub in results.table.groupby([a.column for a in others], sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        out.append(({a.path: value_key(k) for a, k in zip(others, key)}, sub))
    return out


def summarise(table: pd.DataFrame, axis: AxisInfo, metrics) -> pd.DataFrame:
    """One row per axis value (sweep order): cells, failures, and mean and sd of each metric.

    Metrics are averaged over the cells where they are finite: length errors over successful
    cells only, early statistics also over cells whose mapping failed (their matching ran).
    """
    rows = []
    for v in axis.values:
        sub = table[table[axis.column].map(value_key) == v] if axis.column in table.columns else table.iloc[:0]
        ok = sub[sub["status"] == "ok"]
        stages = sub.loc[sub["status"] != "ok", "failure_stage"].dropna()
        row = {"value": v, "label": value_label(v), "n_cells": len(sub), "n_ok": len(ok),
               "n_failed": len(sub) - len(ok),
               "failure": stages.mode().iloc[0] if len(stages) else ""}
        for m in metrics:
            col = sub[m] if m in sub.columns else pd.Series(dtype=float)
            if m.startswith(("pct_error_", "mean_abs_pct_error", "length_")):
                col = ok[m] if m in ok.columns else col.iloc[:0]
            col = pd.to_numeric(col, errors="coerce").dropna()
            row[m] = float(col.mean()) if len(col) else math.nan
            row[m + "_sd"] = float(col.std(ddof=1)) if len(col) > 1 else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def error_columns(table: pd.DataFrame) -> list[str]:
    """Per-length %E columns, in the order the table has them."""
    return [c for c in table.columns if c.startswith("pct_error_")]


def bar_columns(table: pd.DataFrame) -> list[str]:
    """Per-scale-bar %E columns (targets), in the order the table has them."""
    return [c for c in table.columns if c.startswith("bar_") and c.endswith("_pct_error")]


@dataclass
class AxisFinding:
    """What the analysis found along one axis within one group of the other axes."""

    axis: str
    column: str
    group: dict
    summary: pd.DataFrame
    lowest_error_value: object = None
    lowest_error: float = math.nan
    inlier_peaks: list = field(default_factory=list)
    highest_inlier_value: object = None
    compromise_value: object = None
    error_at_compromise: float = math.nan
    agrees: bool | None = None
    #: The rule applied to each seed alone: that seed's own early statistics against that
    #: seed's own lowest error (see :func:`findings`).
    per_seed: list = field(default_factory=list)
    #: Friedman's test of the error across the settings measured on every seed
    #: (:func:`setting_effect`); None where it cannot be run.
    effect: SettingEffect | None = None
    #: Settings the test left out because some seed's cell failed there.
    effect_left_out: list = field(default_factory=list)

    @property
    def seed_agreement(self) -> tuple[int, int]:
        """``(seeds where the rule picked that seed's lowest-error setting, seeds compared)``."""
        compared = [s for s in self.per_seed if s.agrees is not None]
        return sum(s.agrees for s in compared), len(compared)

    @property
    def error_difference(self) -> float:
        """How much more mean |%E| the compromise pick has than the best setting (percentage points)."""
        return self.error_at_compromise - self.lowest_error

    def to_json(self) -> dict:
        return _jsonable({
            "axis": self.axis, "column": self.column, "group": self.group,
            "lowest_error_value": self.lowest_error_value, "lowest_error": self.lowest_error,
            "inlier_peak_values": self.inlier_peaks, "highest_inlier_value": self.highest_inlier_value,
            "compromise_value": self.compromise_value, "error_at_compromise": self.error_at_compromise,
            "error_difference": self.error_difference, "agrees": self.agrees,
            "per_seed": [vars(v) for v in self.per_seed],
            "seed_agreement": dict(zip(("agree", "compared"), self.seed_agreement)),
            "setting_effect": vars(self.effect) if self.effect else None,
            "setting_effect_left_out": self.effect_left_out,
            "settings": self.summary.drop(columns=["label"]).to_dict(orient="records"),
        })


@dataclass(frozen=True)
class SeedVerdict:
    """The rule and the lowest error along one axis for one seed's cells alone."""

    seed: int
    lowest_error_value: object
    compromise_value: object
    #: None where either is undefined (no ok cell, or no finite percent inliers).
    agrees: bool | None
    #: Settings the rule chose among for this seed (those with a finite first-three percent
    #: inliers, failed reconstructions included): a pick at random among them agrees 1 in this
    #: many. Counting only the measured settings would make a sweep where one setting survives
    #: look like a coin that always lands right, while the rule did the work of avoiding failures.
    n_settings: int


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


@dataclass(frozen=True)
class Agreement:
    """How often the rule picked the lowest-error setting, over seed-by-seed trials."""

    agree: int
    compared: int
    #: Wilson 95 % interval of the rate.
    low: float
    high: float
    #: The rate a pick at random among each trial's settings (those the rule chose among) would reach on average.
    chance: float

    @property
    def rate(self) -> float:
        return self.agree / self.compared if self.compared else math.nan


def pooled_agreement(verdicts) -> Agreement:
    """The agreement rate of the rule over seed verdicts (several axes and sweeps pooled), with
    its Wilson interval and the chance rate; verdicts that cannot be compared are left out."""
    compared = [v for v in verdicts if v.agrees is not None]
    k, n = sum(v.agrees for v in compared), len(compared)
    lo, hi = wilson_interval(k, n)
    chance = float(np.mean([1.0 / v.n_settings for v in compared])) if compared else math.nan
    return Agreement(k, n, lo, hi, chance)


def find(summary: pd.DataFrame, axis: AxisInfo, group: dict) -> AxisFinding:
    """Apply the rules to one summarised axis."""
    f = AxisFinding(axis.path, axis.column, group, summary)
    values = list(summary["value"])
    i = lowest_error(summary[ERROR], summary["n_failed"]) if ERROR in summary else None
    if i is not None:
        f.lowest_error_value, f.lowest_error = values[i], float(summary[ERROR].iloc[i])
    inl = summary.get("first3_pct_inliers", pd.Series([math.nan] * len(values)))
    c = compromise(inl, summary.get("first3_pct_matched", inl * math.nan),
                   summary.get("first3_features", inl * math.nan))
    f.inlier_peaks = [values[k] for k in c.peaks]
    h = highest_inliers(inl)
    f.highest_inlier_value = values[h] if h is not None else None
    if c.index is not None:
        f.compromise_value = values[c.index]
        f.error_at_compromise = float(summary[ERROR].iloc[c.index]) if ERROR in summary else math.nan
    if c.index is not None and i is not None:
        f.agrees = f.compromise_value == f.lowest_error_value
    return f


#: The axis of a list of scenes: a grouping (one optimum per subject), never a setting to pick.
SUBJECT_AXIS = "scene"


#: The scale bars' mean |%E|: a measure every subject carrying targets shares.
BARS = "bars_mean_abs_pct_error"


def findings(results: Results) -> list[AxisFinding]:
    metrics = [ERROR, *error_columns(results.table), *EARLY, "registered"]
    if BARS in results.table.columns:
        metrics.append(BARS)
    out = []
    for axis in results.axes:
        if axis.path == SUBJECT_AXIS:
            continue
        for group, sub in groups(results, axis):
            f = find(summarise(sub, axis, metrics), axis, group)
            # Seed by seed: the rule on one seed's statistics against that seed's lowest error,
            # so the agreement has as many trials as seeds (the paper's claim is per sweep).
            for seed in sorted(pd.unique(sub["seed"])):
                one = summarise(sub[sub["seed"] == seed], axis, [ERROR, *EARLY])
                g = find(one, axis, group)
                choices = one.get("first3_pct_inliers", pd.Series(dtype=float)).astype(float)
                f.per_seed.append(SeedVerdict(_jsonable(seed), g.lowest_error_value, g.compromise_value,
                                              g.agrees, int(np.isfinite(choices).sum())))
            f.effect, f.effect_left_out = setting_effect(sub, axis)
            out.append(f)
    return out


def setting_effect(sub: pd.DataFrame, axis: AxisInfo, metric: str = ERROR) -> tuple[SettingEffect | None, list]:
    """Friedman's test (:func:`friedman_permutation`) of ``metric`` along ``axis`` over the
    settings measured on every seed of ``sub``, and the settings left out for a failed cell."""
    if metric not in sub.columns or axis.column not in sub.columns:
        return None, []
    # Only the three columns it needs: a copy of a wide, fragmented table warns and costs.
    ok = sub.loc[sub["status"] == "ok", ["seed", axis.column, metric]]
    ok = ok.assign(_v=ok[axis.column].map(value_key), _e=pd.to_numeric(ok[metric], errors="coerce"))
    seeds = sorted(pd.unique(sub["seed"]))
    grid = ok.groupby(["seed", "_v"])["_e"].mean()
    present = set(sub[axis.column].map(value_key))
    cols, left_out = [], []
    for v in axis.values:
        if v not in present:
            continue  # not in this group (or not run)
        col = [grid.get((s, v), math.nan) for s in seeds]
        (cols if all(math.isfinite(e) for e in col) else left_out).append((v, col))
    effect = friedman_permutation(np.array([c for _, c in cols]).T) if cols else None
    return effect, [v for v, _ in left_out]


def correlations(table: pd.DataFrame) -> list[dict]:
    """Spearman rho of each early statistic against mean |%E| across successful cells."""
    ok = table[table["status"] == "ok"]
    out = []
    for stat in EARLY:
        if stat not in ok.columns or ERROR not in ok.columns:
            continue
        rho, p, n = spearman(pd.to_numeric(ok[stat], errors="coerce"), pd.to_numeric(ok[ERROR], errors="coerce"))
        out.append({"statistic": stat, "rho": rho, "p_value": p, "n_cells": n})
    return out


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
