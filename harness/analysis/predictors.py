"""Early predictors of the lowest-error setting, judged out of sample (issue 32).

A *rule* reads the first images' statistics of every setting of one trial (the first three
images' features, putative matches, verified inliers and their percentages, and their geometry:
the verified matches' coverage and a three-view mini-reconstruction, see
:mod:`harness.pipeline.early_geometry`) and picks one setting. A *case* is one trial of one axis of one sweep: the rule's inputs per setting, the
trial's error per setting (NaN where the cell failed) and the full grid's equivalence set. A
pick is scored by its regret, the picked setting's error minus the trial's lowest (a pick that
failed costs as much as the worst setting that did not: a researcher who followed it lost the
reconstruction), normalised by the regret a pick at random would expect in that trial (0: the
best; 1: no better than chance), and by whether it lies in the equivalence set.

:func:`leave_one_out` then asks the question the paper's promise poses: choose the rule that did
best on every other sweep (or subject), apply it to the one held out, and compare what it costs
there with the paper's rule on the same trials. Rules must be compared on the same trials: the
geometry rules (:data:`GEOMETRY_RULES`) can pick only where a table recorded the geometry
(:func:`has_geometry`), so they are chosen among only over those trials, and the count rules
(:data:`COUNT_RULES`) over every trial. Pure functions of plain arrays, tested on
hand-worked cases in tests/analysis/test_predictors.py; ``harness evaluate rules``
(:mod:`harness.analysis.out_of_sample`) runs them over results folders.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from harness.analysis.load import EARLY
from harness.analysis.rules import compromise, flat_line
from harness.pipeline.early_geometry import COLUMNS as GEOMETRY_COLUMNS


def _argmax(values) -> int | None:
    y = np.asarray(values, float)
    if not np.isfinite(y).any() or flat_line(y):
        return None  # nothing to point at (a reconstruction option leaves the first images alone)
    return int(np.nanargmax(y))


def _argmin(values) -> int | None:
    return _argmax(-np.asarray(values, float))


def _col(s: dict, name: str) -> np.ndarray:
    """A statistic over the settings; NaN throughout where the table lacks it (a table made before
    the cell recorded the first images' geometry)."""
    if name in s:
        return np.asarray(s[name], float)
    return np.full(len(np.asarray(next(iter(s.values())))), math.nan)


def _mapped(s: dict, name: str) -> np.ndarray:
    """A mini-reconstruction figure, NaN for the settings whose three images did not all map."""
    return np.where(_col(s, "first3_mini_registered") >= 3, _col(s, name), math.nan)


def _ratio(a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0, a / b, math.nan)


#: The rules that read the paper's counts, which every table has.
_COUNTS: dict[str, tuple[str, Callable[[dict], int | None]]] = {
    "paper": ("the paper's rule: the % inliers peak that best balances % matched and features",
              lambda s: compromise(s["first3_pct_inliers"], s["first3_pct_matched"], s["first3_features"]).index),
    "max-pct-inliers": ("the highest % inliers", lambda s: _argmax(s["first3_pct_inliers"])),
    "max-inliers": ("the most verified inliers", lambda s: _argmax(s["first3_inliers"])),
    "max-putative": ("the most putative matches", lambda s: _argmax(s["first3_putative"])),
    "max-pct-matched": ("the highest % matched", lambda s: _argmax(s["first3_pct_matched"])),
    "max-features": ("the most features", lambda s: _argmax(s["first3_features"])),
    "max-inlier-share": ("the most verified inliers per feature (% matched x % inliers)",
                         lambda s: _argmax(_ratio(s["first3_inliers"], s["first3_features"]))),
    "max-inliers-x-pct": ("the most inliers weighted by their share (inliers x % inliers)",
                          lambda s: _argmax(np.asarray(s["first3_inliers"], float) * np.asarray(s["first3_pct_inliers"], float))),
}

#: The rules that read the first images' geometry (harness.pipeline.early_geometry), which tables
#: made before the cell recorded it lack: no pick there.
_GEOMETRY: dict[str, tuple[str, Callable[[dict], int | None]]] = {
    "max-coverage": ("the verified matches covering most of the first images",
                     lambda s: _argmax(_col(s, "first3_coverage_pct"))),
    "max-inliers-x-coverage": ("the most verified inliers weighted by their coverage",
                               lambda s: _argmax(_col(s, "first3_inliers") * _col(s, "first3_coverage_pct"))),
    "max-tri-angle": ("the widest triangulation angle of the three-view mini-reconstruction",
                      lambda s: _argmax(_mapped(s, "first3_tri_angle_deg"))),
    "min-mini-reproj": ("the lowest reprojection error of the mini-reconstruction, as an angle (pixels over the "
                        "image's width: a resize would lower the pixels)",
                        lambda s: _argmin(_ratio(_mapped(s, "first3_mini_reproj_px"), _col(s, "image_width")))),
    "max-mini-points": ("the most points in the mini-reconstruction", lambda s: _argmax(_mapped(s, "first3_mini_points"))),
    "max-mini-track": ("the longest mean track of the mini-reconstruction",
                       lambda s: _argmax(_mapped(s, "first3_mini_track_length"))),
}
#: name -> (what it picks, the rule). Every rule reads a dict of first-three statistics, each an
#: array over the settings in axis order.
RULES = {**_COUNTS, **_GEOMETRY}
COUNT_RULES, GEOMETRY_RULES = tuple(_COUNTS), tuple(_GEOMETRY)
#: The statistics the rules read: the paper's counts, the first images' geometry and the
#: preprocessed images' width (which turns a reprojection error in pixels into an angle).
STATISTICS = (*EARLY, *GEOMETRY_COLUMNS, "image_width")


@dataclass(frozen=True)
class Case:
    """One trial of one axis of one sweep."""

    sweep: str
    subject: str
    axis: str
    stats: dict  # statistic -> array over the settings
    errors: np.ndarray  # over the settings, NaN where the cell failed
    equivalent: tuple[int, ...]  # the full grid's equivalence set (setting indices)


def has_geometry(case: Case) -> bool:
    """Whether the case's table recorded the first images' geometry (every rule can read it)."""
    return bool(np.isfinite(_col(case.stats, "first3_mini_registered")).any())


def score(case: Case, pick: int | None) -> tuple[float, float, bool] | None:
    """``(regret, normalised regret, in the equivalence set)`` of ``pick`` in ``case``; None
    where the rule made no pick or the trial has fewer than two settings that did not fail or
    all of them tie (nothing to lose)."""
    e = np.asarray(case.errors, float)
    fin = e[np.isfinite(e)]
    if pick is None or len(fin) < 2:
        return None
    random = float(np.mean(fin - fin.min()))
    if random == 0:
        return None
    value = e[pick] if math.isfinite(e[pick]) else fin.max()
    r = float(value - fin.min())
    return r, r / random, pick in case.equivalent


@dataclass(frozen=True)
class RuleScore:
    rule: str
    cases: int  # cases the rule picked in
    regret: float  # mean, percentage points
    normalised: float  # mean normalised regret (1: a pick at random)
    low: float  # 95 % t-interval of the mean normalised regret
    high: float
    in_equivalence: int


def _interval(x) -> tuple[float, float, float]:
    from scipy.stats import t

    x = np.asarray(x, float)
    m = float(x.mean())
    if len(x) < 2:
        return m, math.nan, math.nan
    half = float(t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return m, m - half, m + half


def evaluate(rule: str, cases: list[Case]) -> RuleScore | None:
    """Mean regret of ``rule`` over the ``cases`` it picks in."""
    scored = [s for c in cases if (s := score(c, RULES[rule][1](c.stats))) is not None]
    if not scored:
        return None
    m, low, high = _interval([s[1] for s in scored])
    return RuleScore(rule, len(scored), float(np.mean([s[0] for s in scored])), m, low, high,
                     sum(s[2] for s in scored))


@dataclass(frozen=True)
class HeldOut:
    """One fold: the rule chosen on the other folds and both rules' cost on this one."""

    fold: str
    chosen: str
    chosen_score: RuleScore | None
    paper_score: RuleScore | None


@dataclass(frozen=True)
class OutOfSample:
    by: str  # "sweep" or "subject"
    folds: tuple[HeldOut, ...]
    #: Over every held-out case both rules picked in: the chosen rule's normalised regret minus
    #: the paper's, mean and 95 % t-interval (below zero: the chosen rule costs less).
    difference: float
    low: float
    high: float
    cases: int

    @property
    def beats_paper(self) -> bool:
        return math.isfinite(self.high) and self.high < 0


def leave_one_out(cases: list[Case], by: str = "sweep", rules=None) -> OutOfSample:
    """For each fold (a sweep, or a subject) held out: the rule with the lowest mean normalised
    regret on the other folds (ties: the order of ``rules``), and both it and the paper's rule
    scored on the held-out fold."""
    rules = list(RULES) if rules is None else list(rules)
    key = (lambda c: c.sweep) if by == "sweep" else (lambda c: c.subject)
    folds = sorted({key(c) for c in cases})
    held, diffs = [], []
    for fold in folds:
        train = [c for c in cases if key(c) != fold]
        test = [c for c in cases if key(c) == fold]
        scores = {r: evaluate(r, train) for r in rules}
        ranked = [r for r in rules if scores[r] is not None]
        if not ranked:
            continue
        chosen = min(ranked, key=lambda r: (scores[r].normalised, rules.index(r)))
        held.append(HeldOut(fold, chosen, evaluate(chosen, test), evaluate("paper", test)))
        for c in test:
            a, b = score(c, RULES[chosen][1](c.stats)), score(c, RULES["paper"][1](c.stats))
            if a is not None and b is not None:
                diffs.append(a[1] - b[1])
    m, low, high = _interval(diffs) if diffs else (math.nan, math.nan, math.nan)
    return OutOfSample(by, tuple(held), m, low, high, len(diffs))
