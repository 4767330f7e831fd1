"""The paper's figures from a results table, as PNG and PDF, one journal column wide per panel
column, text at least 6 pt.

For every swept axis:

* ``paper_<axis>``: the paper's comparison in one figure, stacked panels on one x axis (one
  column of panels per combination of the other axes, each with its own y scale): the length
  error (each length's signed %E, mean |%E| with each seed as a point and a 95 % t-interval of
  the mean over seeds; paper Figs 3, 4, 7, 11), percent matched and percent inliers of the first
  three images (Figs 5, 8, 12), and their features, putative and inlier counts (Figs 6, 9, 13);
* ``early_<axis>``: each early statistic against mean |%E|, one point per successful cell, with
  Spearman's rho and its p (the claim under test, drawn);
* ``heatmap_<a>_<b>`` when exactly two axes are swept: mean |%E| over both.

Points are drawn where they are: a numeric axis places every mean at its value (the per-length
series are offset by a fixed small fraction of the axis range, never by the gaps between
values); a categorical axis (a zip group, a list of scenes) gets categorical ticks and markers
without a trend line. Failed cells are drawn, not dropped, in a colour outside the series cycle.
Where a few far points would squash the rest (a 27 % error among 0-2 %), the error axis is
linear near zero and logarithmic beyond (said on the panel), so no point is moved or clipped.
:func:`caption` says what the bars are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from harness.analysis.figstyle import (  # noqa: E402, F401 - the style's names, importable from here as before
    COLUMN_WIDTH_IN,
    DODGE_FRACTION,
    FAILED_COLOR,
    MIN_FONT_PT,
    PAGE_WIDTH_IN,
    ROW_HEIGHT_IN,
    SEED_COLOR,
    STYLE,
    _short,
    axis_label,
    dodge_offsets,
    fitting_x_ticks,
    new_figure,
    save_figure,
    styled,
    symlog_axis,
    symlog_threshold,
    symlog_ticks,
    t_interval,
)
from harness.analysis.findings import BARS
from harness.analysis.load import (
    EARLY,
    ERROR,
    AxisInfo,
    Results,
    bar_columns,
    error_columns,
    groups,
    value_key,
    value_label,
)
from harness.analysis.significance import spearman
from harness.errors import Status
from harness.store.layout import figure_name


def seed_kind(table) -> str:
    """What a table's seeds are as trials: ``photographs`` (one photograph set: only RANSAC's draws
    differ), ``independent`` (each draws the placement, start angle, lights and print: the sweep's
    ``trials:``), ``partial`` (some of those) or ``shared`` (one render set: sensor and RANSAC only)."""
    if "photos_given" in table and table["photos_given"].notna().all():
        return "photographs"
    drawn = _drawn(table)
    if {"placement", "start_angle", "lights", "texture"} <= drawn:
        return "independent"
    return "partial" if drawn - {"sensor"} else "shared"


def _drawn(table) -> set[str]:
    return set(" ".join(table["trial_vary"].dropna().astype(str)).split()) if "trial_vary" in table else set()


def scatter_note(table) -> str:
    """The words after a resolution figure (trials needed): whether a lab's trials would scatter more."""
    return {"photographs": "the seeds share the photographs: independent captures scatter more",
            "independent": "the seeds are independent trials of the set-up",
            "partial": "the seeds draw part of a trial: independent trials of the whole set-up scatter more",
            "shared": "the seeds share renders: a lab's independent trials scatter more"}[seed_kind(table)]


def caption(results: Results) -> str:
    """The line under a figure: what its points and bars are, over how many seeds, and what
    the seeds vary."""
    n = int(results.table["seed"].nunique())
    if n < 2:
        return ("One seed: each point is that seed's cell; there is no interval. Failed cells are marked "
                "in magenta.")
    head = (f"Lines: the mean over {n} seeds (successful cells); grey points: each seed; bars: 95 % "
            f"t-interval of the mean over the seeds (n = {n}).")
    kind, drawn = seed_kind(results.table), _drawn(results.table)
    if kind == "independent":
        return (f"{head} Each seed is an independent trial: it draws the subject's placement and turn on the "
                f"turntable, the start angle, the lights and the print{', and the sensor' if 'sensor' in drawn else ''} "
                "(the sweep's trials:). Failures in magenta.")
    if kind == "photographs":
        varies = "the same photographs for every seed: the seeds differ only in RANSAC's random draws"
    elif kind == "partial":
        varies = (f"the seeds draw only {', '.join(sorted(drawn))} of a trial (the sweep's trials:); the rest of the "
                  "set-up is shared")
    else:
        varies = ("one render set shared by every seed: the seeds differ in the sensor's noise, exposure and "
                  "white-balance drift and RANSAC, not in placement, light or print")
    return (f"{head} The seeds are not independent trials ({varies}), so the bars understate a lab's "
            "trial-to-trial scatter. Failures in magenta.")


# --------------------------------------------------------------------------------------------
# One axis


@dataclass
class _Column:
    """One column of panels: a combination of the other axes and its cells."""

    group: dict
    table: pd.DataFrame
    x: np.ndarray


def _positions(axis: AxisInfo) -> tuple[np.ndarray, list[str] | None]:
    if axis.numeric:
        return np.asarray([float(v) for v in axis.values]), None
    return np.arange(len(axis.values), dtype=float), [axis.label(v) for v in axis.values]


def _cells(table: pd.DataFrame, axis: AxisInfo, v, column: str, ok_only: bool) -> pd.DataFrame:
    # Only the columns needed: a slice of a wide, fragmented table warns and costs when assigned to.
    table = table[[c for c in dict.fromkeys((axis.column, "status", "seed", column)) if c in table]]
    sub = table[table[axis.column].map(value_key) == v] if axis.column in table else table.iloc[:0]
    if ok_only:
        sub = sub[sub["status"] == Status.OK]
    if column not in sub:
        return sub.iloc[:0].assign(_y=[])
    return sub.assign(_y=pd.to_numeric(sub[column], errors="coerce")).dropna(subset=["_y"])


def _stat(col: _Column, axis: AxisInfo, column: str, ok_only: bool):
    rows = [t_interval(_cells(col.table, axis, v, column, ok_only)["_y"]) for v in axis.values]
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


class _Panel:
    """One panel, remembering the values it drew so far points can rescale its axis."""

    def __init__(self, ax, categorical: bool):
        self.ax, self.categorical, self.ys = ax, categorical, []

    def series(self, x, y, half=None, label=None, **kw):
        if self.categorical:
            kw["linestyle"] = "none"
        ok = np.isfinite(y)
        if not ok.any():
            return
        if half is not None and np.isfinite(half).any():
            h = np.where(np.isfinite(half), half, 0)
            line = self.ax.errorbar(x[ok], y[ok], yerr=h[ok], label=label, capsize=1.5, elinewidth=0.6, **kw)[0]
        else:
            (line,) = self.ax.plot(x[ok], y[ok], label=label, **kw)
        self.ys += [(xi, yi, line.get_color()) for xi, yi in zip(x[ok], y[ok])]

    def rescale(self) -> None:
        """A symmetric-log y axis where far points would squash the rest (:func:`symlog_threshold`)."""
        t = symlog_threshold([y for _, y, _ in self.ys])
        if t is None:
            return
        ys = [y for _, y, _ in self.ys]
        symlog_axis(self.ax, t, min(ys), max(ys))
        self.ax.axhspan(-t, t, color="0.93", zorder=0, linewidth=0)
        # Said in the legend, not on the panel, where it lay over the lowest points.
        self.ax.plot([], [], linestyle="none", label=f"error axis: linear within ±{t:g}, log beyond")


def _mark_failures(ax, col: _Column, axis: AxisInfo) -> None:
    import matplotlib.transforms as mtransforms

    trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    for xi, v in zip(col.x, axis.values):
        sub = col.table[col.table[axis.column].map(value_key) == v] if axis.column in col.table else col.table.iloc[:0]
        n, failed = len(sub), int((sub["status"] != Status.OK).sum())
        if n and failed == n:
            ax.plot([xi], [1.05], "x", color=FAILED_COLOR, markersize=5, transform=trans, clip_on=False,
                    label="failed (every seed)")
        elif failed:
            ax.annotate(f"{failed}/{n} failed", (xi, 1.02), xycoords=trans, color=FAILED_COLOR, fontsize=MIN_FONT_PT,
                        ha="center", va="bottom", annotation_clip=False)


def _errors(panel: _Panel, col: _Column, axis: AxisInfo, results: Results) -> None:
    lengths, bars = error_columns(results.table), bar_columns(results.table)
    x = col.x
    for off, c in zip(dodge_offsets(x, len(lengths)), lengths):
        y, _ = _stat(col, axis, c, True)
        panel.series(x + off, y, label=c.replace("pct_error_", ""), marker="o", markersize=2, linewidth=0.6, alpha=0.8)
    for c in bars:
        y, _ = _stat(col, axis, c, True)
        panel.series(x, y, label="bar " + c[len("bar_"):-len("_pct_error")], linestyle="--", marker=".", linewidth=0.6)
    if bars and BARS in results.table:
        y, half = _stat(col, axis, BARS, True)
        panel.series(x, y, half, label="bars mean |%E|", color="0.35", linestyle="--", marker="D", markersize=2.5)
    for xi, v in zip(x, axis.values):
        seeds = _cells(col.table, axis, v, ERROR, True)["_y"].to_numpy()
        if len(seeds):
            panel.ax.plot(np.full(len(seeds), xi), seeds, "o", color=SEED_COLOR, markersize=2, zorder=3,
                          label="mean |%E|, each seed")
            panel.ys += [(xi, s, SEED_COLOR) for s in seeds]
    y, half = _stat(col, axis, ERROR, True)
    label = "mean |%E| (95 % interval)" if np.isfinite(half).any() else "mean |%E|"
    panel.series(x, y, half, label=label, color="black", linewidth=1.3, marker="s", markersize=3,
                 zorder=4)
    panel.ax.axhline(0, color="0.6", linewidth=0.4)


def _matching(panel: _Panel, col: _Column, axis: AxisInfo, results: Results) -> None:
    for c, label, marker, color in (("first3_pct_matched", "% matched", "o", "tab:blue"),
                                    ("first3_pct_inliers", "% inliers", "^", "tab:orange")):
        y, half = _stat(col, axis, c, False)
        panel.series(col.x, y, half, label=label, marker=marker, color=color)


def _counts(panel: _Panel, col: _Column, axis: AxisInfo, results: Results) -> None:
    for c, label, marker, color in (("first3_features", "features", "o", "tab:green"),
                                    ("first3_putative", "putative matches", "s", "tab:purple"),
                                    ("first3_inliers", "verified inliers", "^", "tab:brown")):
        y, half = _stat(col, axis, c, False)
        panel.series(col.x, y, half, label=label, marker=marker, color=color)


ROWS = ((_errors, "Length error %E (%)"), (_matching, "First three\nimages (%)"),
        (_counts, "First three images\n(count)"))


def _legend(fig, axes) -> None:
    seen: dict = {}
    for ax in np.ravel(axes):  # every panel's entries, each once
        for handle, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, handle)
    if seen:  # below the panels, so it never hides a curve
        fig.legend(seen.values(), seen.keys(), loc="upper center", bbox_to_anchor=(0.5, 0.0),
                   ncol=min(3, len(seen)), frameon=False)


def _title(group: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]} = {value_label(v)}" for k, v in group.items())


def _columns(results: Results, axis: AxisInfo) -> list[_Column]:
    x, _ = _positions(axis)
    return [_Column(g, sub, x) for g, sub in groups(results, axis)]


@styled
def plot_paper(results: Results, axis: AxisInfo, out_dir: Path) -> list[Path]:
    """The paper's comparison along one axis in one figure; returns the files written."""
    return save_figure(paper_figure(results, axis), out_dir / figure_name("paper", axis.column))


@styled
def paper_figure(results: Results, axis: AxisInfo):
    """The figure :func:`plot_paper` writes (a matplotlib ``Figure``)."""
    cols = _columns(results, axis)
    _, ticks = _positions(axis)
    width = COLUMN_WIDTH_IN if len(cols) == 1 else min(PAGE_WIDTH_IN, 2.3 * len(cols))
    fig = new_figure((width, ROW_HEIGHT_IN * len(ROWS)))
    axes = fig.subplots(len(ROWS), len(cols), sharex="col", squeeze=False)
    for j, col in enumerate(cols):
        for i, (draw, ylabel) in enumerate(ROWS):
            ax = axes[i][j]
            panel = _Panel(ax, ticks is not None)
            draw(panel, col, axis, results)
            if i == 0:
                panel.rescale()
                _mark_failures(ax, col, axis)  # above the panel, never on a point
                if col.group:
                    ax.set_title(_title(col.group), pad=12)
            if j == 0:
                ax.set_ylabel(ylabel + (" (dense)" if i == 0 and results.points == "dense" else ""))
            ax.grid(True, linewidth=0.3, alpha=0.5)
        bottom = axes[-1][j]
        bottom.set_xlabel(axis_label(axis))
        if ticks is not None:
            bottom.set_xticks(col.x, ticks, rotation=30, ha="right")
        else:
            bottom.set_xticks(col.x, [axis.label(v) for v in axis.values])
    fig.tight_layout(h_pad=0.4)
    _legend(fig, axes)
    return fig


@styled
def plot_early(results: Results, axis: AxisInfo, out_dir: Path) -> list[Path]:
    """Each early statistic against mean |%E| over the successful cells, with Spearman's rho."""
    fig = early_figure(results, axis)
    return [] if fig is None else save_figure(fig, out_dir / figure_name("early", axis.column))


@styled
def early_figure(results: Results, axis: AxisInfo):
    """The figure :func:`plot_early` writes, or None without early statistics or a successful cell."""
    t = results.table
    ok = t[t["status"] == Status.OK] if ERROR in t else t.iloc[:0]
    stats = [s for s in EARLY if s in t.columns]
    if not stats or ok.empty:
        return None
    err = pd.to_numeric(ok[ERROR], errors="coerce")
    linthresh = symlog_threshold(err.to_numpy(float))
    entries = len(axis.values) + (linthresh is not None)
    # Past six entries the legend goes under the panels, four a row: in the empty sixth panel two
    # columns of nine spilled over the panel beside it.
    below = 0.0 if entries <= 6 else 0.2 + 0.12 * math.ceil(entries / 4)
    fig = new_figure((COLUMN_WIDTH_IN, 2.5 + below))
    axes = fig.subplots(2, 3, sharey=True, squeeze=False).ravel()
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    colors = {v: cmap(k / max(1, len(axis.values) - 1)) for k, v in enumerate(axis.values)}
    for ax, stat in zip(axes, stats):
        x = pd.to_numeric(ok[stat], errors="coerce")
        keys = ok[axis.column].map(value_key) if axis.column in ok else pd.Series([None] * len(ok))
        for v in axis.values:
            m = (keys == v).to_numpy()
            ax.plot(x[m], err[m], "o", markersize=2.2, color=colors[v], label=axis.label(v))
        if linthresh is not None:  # one far error would squash the rest: logarithmic beyond
            symlog_axis(ax, linthresh, 0.0, float(err.max()))
        fitting_x_ticks(ax, 3)
        rho, p, n = spearman(x, err)
        ax.set_title(f"rho {rho:+.2f}, p {p:.2g}" if math.isfinite(rho) else f"rho – (n {n})", fontsize=MIN_FONT_PT)
        ax.set_xlabel(stat.replace("first3_", "").replace("pct_", "% ").replace("_", " "), fontsize=MIN_FONT_PT)
        ax.grid(True, linewidth=0.3, alpha=0.5)
    axes[0].set_ylabel("mean |%E| (%)")
    axes[3].set_ylabel("mean |%E| (%)")
    last = axes[len(stats)] if len(stats) < len(axes) else None
    for ax in axes[len(stats):]:
        ax.axis("off")
    _early_legend(fig, axes[0], last, axis, linthresh, below)
    return fig


def _early_legend(fig, first, last, axis: AxisInfo, linthresh, below: float) -> None:
    """The early figure's legend: in the empty sixth panel, or under the panels (``below``: its
    height in inches, 0 for the panel); then the layout."""
    handles, labels = first.get_legend_handles_labels()
    title = axis_label(axis) if len(axis_label(axis)) <= 24 else " | ".join(_short(c) for c in axis.column.split(" | "))
    if linthresh is not None:
        handles.append(first.plot([], [], linestyle="none")[0])
        labels.append(f"y linear within ±{linthresh:g} %, log beyond")
    style = dict(title=title, frameon=False, fontsize=MIN_FONT_PT, title_fontsize=MIN_FONT_PT, columnspacing=0.8,
                 handletextpad=0.3)
    if handles and below:
        fig.legend(handles, labels, loc="lower center", ncol=4, **style)
        fig.tight_layout(h_pad=0.5, w_pad=0.3, rect=(0, below / fig.get_figheight(), 1, 1))
        return
    if last is not None and handles:
        last.legend(handles, labels, loc="center", **style)
    fig.tight_layout(h_pad=0.5, w_pad=0.3)


@styled
def plot_heatmap(results: Results, a: AxisInfo, b: AxisInfo, out_dir: Path) -> list[Path]:
    """Mean |%E| over two axes; failed combinations are left blank and marked."""
    t = results.table
    grid = np.full((len(b.values), len(a.values)), math.nan)
    failed = np.zeros_like(grid, bool)
    for i, vb in enumerate(b.values):
        for j, va in enumerate(a.values):
            sub = t[(t[a.column].map(value_key) == va) & (t[b.column].map(value_key) == vb)]
            ok = sub[sub["status"] == Status.OK]
            if len(ok):
                grid[i, j] = float(ok[ERROR].mean())
            failed[i, j] = len(sub) > 0 and len(ok) == 0
    fig = new_figure((COLUMN_WIDTH_IN, 2.6))
    ax = fig.subplots()
    im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
    for i, j in zip(*np.nonzero(failed)):
        ax.text(j, i, "failed", ha="center", va="center", color=FAILED_COLOR, fontsize=MIN_FONT_PT)
    for i, j in zip(*np.nonzero(np.isfinite(grid))):
        ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", color="white", fontsize=MIN_FONT_PT)
    ax.set_xticks(range(len(a.values)), [a.label(v) for v in a.values])
    ax.set_yticks(range(len(b.values)), [b.label(v) for v in b.values])
    ax.set_xlabel(axis_label(a))
    ax.set_ylabel(axis_label(b))
    fig.colorbar(im, ax=ax, label="mean |%E| (%)")
    fig.tight_layout()
    return save_figure(fig, out_dir / figure_name("heatmap", a.column, b.column))


def plot_axis(results: Results, axis: AxisInfo, out_dir: Path) -> list[Path]:
    """The figures of one axis (:func:`plot_paper`, :func:`plot_early`); returns the files written."""
    return plot_paper(results, axis, out_dir) + plot_early(results, axis, out_dir)


def plot_results(results: Results, out_dir: Path) -> list[Path]:
    """Every figure of a results folder into ``out_dir``; returns the files written."""
    from harness.store.layout import claim

    out_dir = claim(Path(out_dir), "figures")
    written = []
    for axis in results.axes:
        written += plot_axis(results, axis, out_dir)
    if len(results.axes) == 2:
        written += plot_heatmap(results, *results.axes, out_dir)
    return written
