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
folder); :mod:`harness.analysis.report` writes the report from them, with :mod:`harness.analysis.plot`'s figures.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from harness.errors import ConfigError, Status
from harness.store.layout import GRID_FILE, SWEEP_FILE, TABLE_FILE
from harness.sweep.grid import Grid

#: Early statistics of the first three images, as the paper's Figs 5, 6, 8, 9, 12 and 13 plot.
EARLY = ("first3_features", "first3_putative", "first3_inliers", "first3_pct_matched", "first3_pct_inliers")
ERROR = "mean_abs_pct_error"


# --------------------------------------------------------------------------------------------
# Results folders


@dataclass(frozen=True)
class AxisInfo:
    """A swept parameter as the table shows it."""

    path: str  # key path in the sweep file, e.g. preprocess[0].clip_limit
    column: str  # its column in results.csv
    values: tuple  # in sweep order
    #: The sweep's readable name of each value (``labels:``), or None: the values themselves.
    labels: tuple | None = None

    def label(self, v) -> str:
        """A value's readable name: the sweep's ``labels:`` entry, else :func:`value_label`."""
        if self.labels is not None and v in self.values:
            return self.labels[self.values.index(v)]
        return value_label(v)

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


def committed_points(folder: Path) -> str:
    """The points a folder's report ranked by ("dense" where its report.md says it measured on
    the dense stage's cloud, else "sparse"): how the committed results are analysed again."""
    report = Path(folder) / "report.md"
    return "dense" if report.is_file() and "(the dense stage's cloud)" in report.read_text() else "sparse"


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
    bad = sorted(set(table["status"].astype(str)) - set(Status))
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
    from harness.subjects import builtin_only
    from harness.sweep.grid import Limits
    from harness.sweep.parser import load_sweep
    from harness.userfiles import read_bounded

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
    # The saved sweep ran already, perhaps with raised limits: read it without them. It names its
    # inputs where they were (photographs, meshes): on another machine they may be gone.
    try:
        with builtin_only(str(sweep_file)):
            return load_sweep(sweep_file, limits=Limits(max_cells=10**9, max_views=10**9)).grid
    except ConfigError as exc:
        # Whatever the parser refused (an input file not on this machine, a subject's module, an
        # option of another version), the remedy is the same: the grid the folder should carry.
        raise ConfigError([*exc.problems, f"{directory}: has no {GRID_FILE}, so its grid was read from {SWEEP_FILE}, "
                           f"which reads only where the input files it names exist, with the built-in "
                           f"subjects, by a harness that accepts its options; `harness sweep` writes "
                           f"{GRID_FILE} beside the table, and a copied results folder should carry it"]) from None


def load_results(directory: Path, points: str = "sparse") -> Results:
    """Read ``results.csv`` and the grid saved beside it (:func:`read_grid`; ConfigError when
    either is missing or is not what `harness sweep` writes). ``points="dense"``: analyse the
    measurement on the dense cloud (see :func:`on_dense_points`) instead of the sparse points."""
    from harness.engine.results import axis_column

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
    names = dict(sweep.labels)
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
            axes.append(AxisInfo(axis.path, col, tuple(value_key(v) for v in axis.values), names.get(axis.path)))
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
        axes.append(AxisInfo(" | ".join(paths), combined, values, names.get(axis.path)))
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
        ok = sub[sub["status"] == Status.OK]
        stages = sub.loc[sub["status"] != Status.OK, "failure_stage"].dropna()
        row = {"value": v, "label": axis.label(v), "n_cells": len(sub), "n_ok": len(ok),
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
