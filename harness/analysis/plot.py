"""The paper's figures from a results table, as PNG and PDF sized for one journal column.

For every swept axis (one figure each, one panel per combination of the other axes):

* ``errors_<axis>``: per-length percent error and mean |%E| against the parameter (paper Figs
  3, 4, 7, 11); error bars are the sd across seeds;
* ``matching_<axis>``: percent matched and percent inliers of the first three images (Figs 5, 8,
  12);
* ``features_<axis>``: mean extracted features of the first three images (Figs 6, 9, 13);
* ``heatmap_<a>_<b>`` when exactly two axes are swept: mean |%E| over both.

Failed cells are drawn, not dropped: a red cross on the axis where every seed failed, and the
failed/total count where some did.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from harness.analysis.findings import BARS
from harness.analysis.load import (
    EARLY,
    ERROR,
    AxisInfo,
    Results,
    bar_columns,
    error_columns,
    groups,
    summarise,
    value_key,
    value_label,
)
from harness.errors import Status
from harness.store.layout import figure_name

COLUMN_WIDTH_IN = 3.5  # one column of a two-column paper
PANEL_HEIGHT_IN = 2.6

_LABELS = [
    (r"capture_angle_step", "Angle between consecutive views (°)"),
    (r"capture_resolution", "Render resolution (px)"),
    (r"preprocess_\d+_factor", "Downsampling factor"),
    (r"preprocess_\d+_kernel", "Kernel size (−k low pass, +k high pass)"),
    (r"preprocess_\d+_clip_limit", "CLAHE clip limit (0: none)"),
    (r"preprocess_\d+_sigma", "Gaussian sigma (px)"),
    (r"preprocess_\d+_ksize", "Kernel size (px)"),
]


def axis_label(axis: AxisInfo) -> str:
    for pattern, label in _LABELS:
        if re.fullmatch(pattern, axis.column):
            return label
    return axis.path


#: The figures' style, applied inside each plotting call only (the caller's rcParams are left alone).
STYLE = {"font.size": 7, "axes.titlesize": 7, "axes.labelsize": 7, "legend.fontsize": 6,
         "xtick.labelsize": 6, "ytick.labelsize": 6, "lines.linewidth": 1.0,
         "lines.markersize": 3, "savefig.dpi": 300, "pdf.fonttype": 42,
         # Labels, titles and legends come from a table (someone else's, maybe):
         # no '$' in them is read as mathtext, which can fail or draw formulas.
         "text.parse_math": False}


class _Figures:
    """pyplot's figure-making calls without pyplot: each figure belongs to no backend and to no
    pyplot registry, so a notebook's backend, its open figures and its style stay as they were."""

    @staticmethod
    def subplots(*args, figsize=None, **kw):
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        return fig, fig.subplots(*args, **kw)

    @staticmethod
    def figure(figsize=None):
        from matplotlib.figure import Figure

        return Figure(figsize=figsize)

    @staticmethod
    def close(fig) -> None:
        """Nothing to release: the figure is garbage once unreferenced."""


def styled(fn):
    """Run a plotting function inside :data:`STYLE` (``matplotlib.rc_context``)."""
    import functools

    @functools.wraps(fn)
    def run(*args, **kwargs):
        import matplotlib

        with matplotlib.rc_context(STYLE):
            return fn(*args, **kwargs)

    return run


def _style() -> _Figures:
    return _Figures()


def _x(axis: AxisInfo, summary):
    if axis.numeric:
        return np.asarray([float(v) for v in summary["value"]]), None
    return np.arange(len(summary)), list(summary["label"])


def _mark_failures(ax, x, summary):
    import matplotlib.transforms as mtransforms

    trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    all_failed = (summary["n_ok"] == 0) & (summary["n_cells"] > 0)
    if all_failed.any():
        ax.plot(x[all_failed.to_numpy()], np.full(int(all_failed.sum()), 0.03), "x", color="red",
                markersize=6, transform=trans, clip_on=False, label="failed (every seed)")
    some = (summary["n_failed"] > 0) & ~all_failed
    for xi, (_, r) in zip(x[some.to_numpy()], summary[some].iterrows()):
        ax.annotate(f"{r['n_failed']}/{r['n_cells']} failed", (xi, 0.03), xycoords=trans, color="red",
                    fontsize=5, ha="center", va="bottom", rotation=90)


def _panel_title(group: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]} = {value_label(v)}" for k, v in group.items())


def _figure(plt, n_panels: int):
    fig, axes = plt.subplots(1, n_panels, figsize=(COLUMN_WIDTH_IN * (1 if n_panels == 1 else 0.75 * n_panels),
                                                   PANEL_HEIGHT_IN), sharey=True, squeeze=False)
    return fig, axes[0]


def _finish(fig, axes, axis, ticklabels_per_panel, path_stem: Path) -> list[Path]:
    for ax, ticks in zip(axes, ticklabels_per_panel):
        ax.set_xlabel(axis_label(axis))
        if ticks is not None:
            ax.set_xticks(range(len(ticks)), ticks, rotation=30, ha="right")
        ax.grid(True, linewidth=0.3, alpha=0.5)
    handles, labels = axes[0].get_legend_handles_labels()
    seen = {}
    for handle, label in zip(handles, labels):
        seen.setdefault(label, handle)
    fig.tight_layout()
    if seen:  # below the panels, so it never hides a curve
        fig.legend(seen.values(), seen.keys(), loc="upper center", bbox_to_anchor=(0.5, 0.0),
                   ncol=min(4, len(seen)), frameon=False)
    path_stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in (".png", ".pdf"):
        p = path_stem.with_suffix(ext)
        fig.savefig(p, bbox_inches="tight")
        out.append(p)
    return out


def _series(ax, x, summary, column, label, dodge: float = 0.0, **kw):
    x = x + dodge
    y = summary[column].to_numpy(float) if column in summary else np.full(len(x), math.nan)
    sd = summary[column + "_sd"].to_numpy(float) if column + "_sd" in summary else None
    if sd is not None and np.isfinite(sd).any():
        ax.errorbar(x, y, yerr=np.where(np.isfinite(sd), sd, 0), label=label, capsize=2, elinewidth=0.6, **kw)
    else:
        ax.plot(x, y, label=label, **kw)


@styled
def plot_axis(results: Results, axis: AxisInfo, out_dir: Path) -> list[Path]:
    """The three figures of one axis; returns the files written."""
    plt = _style()
    lengths = error_columns(results.table)
    bars = bar_columns(results.table)
    metrics = [ERROR, *lengths, *bars, *([BARS] if bars else []), *EARLY]
    panels = [(g, summarise(sub, axis, metrics)) for g, sub in groups(results, axis)]
    ticks = [_x(axis, s)[1] for _, s in panels]

    def figure(name: str, ylabel: str, draw) -> list[Path]:
        fig, axes = _figure(plt, len(panels))
        for ax, (group, s) in zip(axes, panels):
            x, _ = _x(axis, s)
            draw(ax, x, s)
            _mark_failures(ax, x, s)
            ax.set_title(_panel_title(group))
        axes[0].set_ylabel(ylabel + (" (dense points)" if results.points == "dense" and "%E" in ylabel else ""))
        files = _finish(fig, axes, axis, ticks, out_dir / figure_name(name, axis.column))
        plt.close(fig)
        return files

    def errors(ax, x, s):
        step = np.min(np.diff(np.unique(x))) if len(np.unique(x)) > 1 else 1.0
        for k, col in enumerate(lengths):  # dodged sideways so the error bars stay apart
            _series(ax, x, s, col, col.replace("pct_error_", ""), marker="o", markersize=2.5,
                    dodge=0.06 * step * (k - (len(lengths) - 1) / 2), linewidth=0.8)
        for col in bars:  # scale bars: dashed, so a subject's own lengths stand apart
            _series(ax, x, s, col, "bar " + col[len("bar_"):-len("_pct_error")], linestyle="--", marker=".",
                    linewidth=0.7)
        if bars and ERROR in s and BARS in s and not np.allclose(s[ERROR], s[BARS], equal_nan=True):
            _series(ax, x, s, BARS, "bars mean |%E|", color="0.35", linewidth=1.2, linestyle="--", marker="D",
                    markersize=3)
        _series(ax, x, s, ERROR, "mean |%E|", color="black", linewidth=1.6, marker="s")
        ax.axhline(0, color="0.5", linewidth=0.5)

    def matching(ax, x, s):
        _series(ax, x, s, "first3_pct_matched", "% matched", marker="o")
        _series(ax, x, s, "first3_pct_inliers", "% inliers", marker="^")

    def features(ax, x, s):
        _series(ax, x, s, "first3_features", "mean features", marker="o", color="tab:green")

    written = figure("errors", "Length error %E (%)", errors)
    written += figure("matching", "First three images (%)", matching)
    written += figure("features", "Mean extracted features,\nfirst three images", features)
    return written


@styled
def plot_heatmap(results: Results, a: AxisInfo, b: AxisInfo, out_dir: Path) -> list[Path]:
    """Mean |%E| over two axes; failed combinations are left blank and marked."""
    plt = _style()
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
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, PANEL_HEIGHT_IN))
    im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
    for i, j in zip(*np.nonzero(failed)):
        ax.text(j, i, "failed", ha="center", va="center", color="red", fontsize=5)
    for i, j in zip(*np.nonzero(np.isfinite(grid))):
        ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", color="white", fontsize=5)
    ax.set_xticks(range(len(a.values)), [value_label(v) for v in a.values])
    ax.set_yticks(range(len(b.values)), [value_label(v) for v in b.values])
    ax.set_xlabel(axis_label(a))
    ax.set_ylabel(axis_label(b))
    fig.colorbar(im, ax=ax, label="mean |%E| (%)")
    fig.tight_layout()
    out = []
    for ext in (".png", ".pdf"):
        p = out_dir / f"{figure_name('heatmap', a.column, b.column)}{ext}"
        fig.savefig(p, bbox_inches="tight")
        out.append(p)
    plt.close(fig)
    return out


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
