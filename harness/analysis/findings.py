"""What a sweep found, axis by axis: the rules' picks, seed-by-seed verdicts, agreement rates,
the settings' effect and the early statistics' correlation with the error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from harness.analysis.conclude import conclude
from harness.analysis.load import (
    EARLY,
    ERROR,
    AxisInfo,
    Results,
    error_columns,
    groups,
    summarise,
    value_key,
    value_label,
)
from harness.analysis.rules import compromise, highest_inliers, lowest_error
from harness.analysis.significance import SettingEffect, friedman_permutation, spearman, wilson_interval
from harness.errors import Status
from harness.store.layout import json_safe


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
    #: (over :func:`complete_columns`); None where it cannot be run.
    effect: SettingEffect | None = None
    #: Settings the test left out because some seed's cell failed there.
    effect_left_out: list = field(default_factory=list)
    #: Settings the test left out because some seed has no cell there (a race dropped them, or
    #: the table is not the whole grid).
    effect_not_run: list = field(default_factory=list)
    #: What the trials can conclude (:func:`harness.analysis.conclude.conclude`); None where they cannot.
    conclusion: dict | None = None

    @property
    def seed_agreement(self) -> tuple[int, int]:
        """``(seeds where the rule picked that seed's lowest-error setting, seeds compared)``."""
        compared = [s for s in self.per_seed if s.agrees is not None]
        return sum(s.agrees for s in compared), len(compared)

    def label(self, v) -> str:
        """A setting's readable name, as the table of settings shows it: the sweep's ``labels:``
        entry for it, else :func:`harness.analysis.load.value_label`."""
        if "label" in self.summary and "value" in self.summary:
            for value, label in zip(self.summary["value"], self.summary["label"]):
                if value_key(value) == value_key(v):
                    return str(label)
        return value_label(v)

    @property
    def error_difference(self) -> float:
        """How much more mean |%E| the compromise pick has than the best setting (percentage points)."""
        return self.error_at_compromise - self.lowest_error

    def to_json(self) -> dict:
        return json_safe({
            "axis": self.axis, "column": self.column, "group": self.group,
            "lowest_error_value": self.lowest_error_value, "lowest_error": self.lowest_error,
            "inlier_peak_values": self.inlier_peaks, "highest_inlier_value": self.highest_inlier_value,
            "compromise_value": self.compromise_value, "error_at_compromise": self.error_at_compromise,
            "error_difference": self.error_difference, "agrees": self.agrees,
            "per_seed": [vars(v) for v in self.per_seed],
            "seed_agreement": dict(zip(("agree", "compared"), self.seed_agreement)),
            "setting_effect": vars(self.effect) if self.effect else None,
            "setting_effect_left_out": self.effect_left_out,
            "setting_effect_not_run": self.effect_not_run,
            "conclusion": self.conclusion,
            "settings": self.summary.to_dict(orient="records"),
        })


def summary_namer(axis: dict):
    """For one axis of a ``summary.json`` (an :meth:`AxisFinding.to_json`): a function naming a
    setting by its sweep ``labels:`` entry, which the settings carry, else by its value; '-' for
    none. The file is data: a label that is not text is ignored."""
    names = {str(value_key(s.get("value"))): s["label"] for s in axis.get("settings") or []
             if isinstance(s, dict) and isinstance(s.get("label"), str)}

    def name(v) -> str:
        return "-" if v is None else names.get(str(value_key(v))) or value_label(v)

    return name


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
                f.per_seed.append(SeedVerdict(json_safe(seed), g.lowest_error_value, g.compromise_value,
                                              g.agrees, int(np.isfinite(choices).sum())))
            seeds = sorted(pd.unique(sub["seed"]))
            every = every_setting(sub, axis, seeds)
            values, matrix, left_out = complete_columns(*every[:2])
            f.effect_not_run = not_run(sub, axis, left_out, seeds)
            f.effect_left_out = [v for v in left_out if v not in f.effect_not_run]
            f.effect = friedman_permutation(matrix) if values else None
            f.conclusion = conclude(values, matrix, axis.numeric, {v.seed: v.compromise_value for v in f.per_seed},
                                    every)
            out.append(f)
    return out


def complete_columns(values: list, errors: np.ndarray) -> tuple[list, np.ndarray, list]:
    """Of :func:`every_setting`'s matrix, the columns measured on every seed (what the paired
    tests and Friedman's test need): those settings, their trials x settings matrix, and the
    settings left out for a cell that failed or was not run."""
    keep = [j for j in range(len(values)) if np.isfinite(errors[:, j]).all()]
    return [values[j] for j in keep], errors[:, keep], [v for j, v in enumerate(values) if j not in keep]


def not_run(sub: pd.DataFrame, axis: AxisInfo, values: list, seeds: list) -> list:
    """Those of ``values`` that some seed of ``sub`` has no row for and that failed on no seed
    (a setting that failed and was then dropped counts as failed): what a race dropped as worse,
    in axis order."""
    keys = sub[axis.column].map(value_key)
    have = set(zip(sub["seed"], keys))
    failed = set(keys[sub["status"] != Status.OK])
    return [v for v in values if v not in failed and any((s, v) not in have for s in seeds)]


def correlations(table: pd.DataFrame) -> list[dict]:
    """Spearman rho of each early statistic against mean |%E| across successful cells."""
    ok = table[table["status"] == Status.OK]
    out = []
    for stat in EARLY:
        if stat not in ok.columns or ERROR not in ok.columns:
            continue
        rho, p, n = spearman(pd.to_numeric(ok[stat], errors="coerce"), pd.to_numeric(ok[ERROR], errors="coerce"))
        out.append({"statistic": stat, "rho": rho, "p_value": p, "n_cells": n})
    return out


def every_setting(sub: pd.DataFrame, axis: AxisInfo, seeds: list, metric: str = ERROR) -> tuple[list, np.ndarray, np.ndarray]:
    """The seeds x settings matrix of ``metric`` over every setting of ``sub`` along ``axis``,
    failed cells too (what a rule's regret is read from, :func:`harness.analysis.resolve.regret`, and
    the tests' complete columns, :func:`complete_columns`):
    the settings, the matrix (NaN where a cell failed or was not run) and where a cell ran and
    failed (a status other than ok, or no number)."""
    if metric not in sub.columns or axis.column not in sub.columns or not seeds:
        return [], np.zeros((len(seeds), 0)), np.zeros((len(seeds), 0), bool)
    cells = sub.loc[:, ["seed", "status", axis.column, metric]]
    cells = cells.assign(_v=cells[axis.column].map(value_key), _e=pd.to_numeric(cells[metric], errors="coerce"))
    cells.loc[cells["status"] != Status.OK, "_e"] = math.nan
    ran = cells.groupby(["seed", "_v"])["_e"]
    mean, count = ran.mean(), ran.size()
    present = set(cells["_v"])
    values = [v for v in axis.values if v in present]
    errors = np.array([[mean.get((s, v), math.nan) for v in values] for s in seeds], float).reshape(len(seeds), len(values))
    failed = np.array([[count.get((s, v), 0) > 0 and not math.isfinite(mean.get((s, v), math.nan)) for v in values]
                       for s in seeds], bool).reshape(errors.shape)
    return values, errors, failed
