"""The figures' house style and the pure helpers they are drawn with: sizes, colours, the text
style, axis labels, the 95 % t-interval, the sideways offset of series and the symmetric-log
axis for far points (each tested on hand-worked numbers in tests/analysis/test_plot.py)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from harness.analysis.load import AxisInfo

COLUMN_WIDTH_IN = 3.5  # one column of a two-column paper
PAGE_WIDTH_IN = 7.2  # both columns
ROW_HEIGHT_IN = 1.45
#: Failures: a colour no series takes (matplotlib's default cycle is tab10, which has no magenta).
FAILED_COLOR = "#c800c8"
SEED_COLOR = "0.55"
#: Per-length series are offset sideways by this fraction of the axis range (never of the gaps between values).
DODGE_FRACTION = 0.012
MIN_FONT_PT = 6

_LABELS = [
    (r"capture_angle_step", "Angle between consecutive views (°)", "angle (°)"),
    (r"capture_resolution", "Render resolution (px)", "resolution"),
    (r"preprocess_\d+_factor", "Downsampling factor", "factor"),
    (r"preprocess_\d+_kernel", "Kernel size (−k low pass, +k high pass)", "kernel"),
    (r"preprocess_\d+_clip_limit", "CLAHE clip limit (0: none)", "clip limit"),
    (r"preprocess_\d+_sigma", "Gaussian sigma (px)", "sigma"),
    (r"preprocess_\d+_ksize", "Kernel size (px)", "ksize"),
]


def _short(column: str) -> str:
    for pattern, _, short in _LABELS:
        if re.fullmatch(pattern, column):
            return short
    return column.split("_")[-1] if "_" in column else column


def axis_label(axis: AxisInfo) -> str:
    """The x label: the paper's wording for a known parameter; a zip group's parts by their short
    names ("kernel | factor | clip limit"), never raw key paths."""
    if " | " in axis.column:
        return " | ".join(_short(c) for c in axis.column.split(" | "))
    for pattern, label, _ in _LABELS:
        if re.fullmatch(pattern, axis.column):
            return label
    return axis.path


#: The figures' style, applied inside each plotting call only (the caller's rcParams are left alone).
STYLE = {"font.size": 7, "axes.titlesize": 7, "axes.labelsize": 7, "legend.fontsize": MIN_FONT_PT,
         "xtick.labelsize": MIN_FONT_PT, "ytick.labelsize": MIN_FONT_PT, "lines.linewidth": 1.0,
         "lines.markersize": 3, "savefig.dpi": 300, "pdf.fonttype": 42,
         # Labels, titles and legends come from a table (someone else's, maybe):
         # no '$' in them is read as mathtext, which can fail or draw formulas.
         "text.parse_math": False}


def styled(fn):
    """Run a plotting function inside :data:`STYLE` (``matplotlib.rc_context``)."""
    import functools

    @functools.wraps(fn)
    def run(*args, **kwargs):
        import matplotlib

        with matplotlib.rc_context(STYLE):
            return fn(*args, **kwargs)

    return run


def new_figure(figsize):
    """A figure that belongs to no backend and to no pyplot registry, so a notebook's backend,
    its open figures and its style stay as they were."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


# --------------------------------------------------------------------------------------------
# Pure helpers (tested on hand-worked numbers)


def save_figure(fig, stem: Path) -> list[Path]:
    """``fig`` as ``stem.png`` (300 dpi) and ``stem.pdf`` (vector); returns both paths."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in (".png", ".pdf"):
        p = stem.with_suffix(ext)
        fig.savefig(p, bbox_inches="tight")
        out.append(p)
    return out


def t_interval(values) -> tuple[float, float, int]:
    """``(mean, half-width of its 95 % t-interval, n)`` over the finite values; the half-width
    is NaN below 2 values."""
    from scipy.stats import t

    v = np.asarray([x for x in values if x is not None and math.isfinite(float(x))], float)
    n = len(v)
    if n == 0:
        return math.nan, math.nan, 0
    if n == 1:
        return float(v[0]), math.nan, 1
    return float(v.mean()), float(t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n)), n


def dodge_offsets(x, n_series: int, fraction: float = DODGE_FRACTION) -> np.ndarray:
    """Sideways offsets of ``n_series`` series on x positions ``x``: a fixed ``fraction`` of the
    axis range apart, centred on zero (a 15-degree point stays within a fraction of a degree of 15)."""
    x = np.asarray(x, float)
    span = float(np.ptp(x)) if len(x) > 1 else 1.0
    span = span if span > 0 else 1.0
    return fraction * span * (np.arange(n_series) - (n_series - 1) / 2)


def symlog_threshold(values, squash: float = 8.0) -> float | None:
    """Where one or a few far points would squash the rest onto a line (27 % among 0-2 %), the
    linear range of a symmetric-log y axis that shows the rest (1.5 x the 75th percentile of
    |value|, to one significant digit), else None. Every point stays where it is; beyond the
    threshold the axis is logarithmic. Needs 5 finite values."""
    v = np.abs(np.asarray([x for x in values if math.isfinite(x)], float))
    if len(v) < 5:
        return None
    core = float(np.percentile(v, 75))
    if core <= 0 or v.max() <= squash * core:
        return None
    t = 1.5 * core
    return float(f"{t:.1g}")


def symlog_ticks(t: float, lo: float, hi: float) -> list[float]:
    """Ticks of a symmetric-log axis linear within ``±t``: -t, -t/2, 0, t/2, t, then 1-2-5 steps
    beyond, within ``lo``-``hi``."""
    ticks = [-t, -t / 2, 0.0, t / 2, t]
    for sign, end in ((1, hi), (-1, lo)):
        k = math.floor(math.log10(t))
        while True:
            done = False
            for m in (1, 2, 5):
                v = m * 10.0 ** k
                if v <= t * 1.001:
                    continue
                if v > abs(end) * 1.001:
                    done = True
                    break
                ticks.append(sign * v)
            if done or k > 6:
                break
            k += 1
    return sorted(v for v in set(ticks) if lo - 1e-12 <= v <= hi + 1e-12 or abs(v) <= t)


def tick_rank(v: float, t: float) -> int:
    """Which ticks of a symmetric-log axis give way when they crowd (lower stays): 0 and ``±t``,
    then the decades, ``±t/2``, then the 2s and 5s between decades."""
    a = abs(v)
    if a == 0 or math.isclose(a, t):
        return 0
    if a > t and math.isclose(10 ** round(math.log10(a)), a):
        return 1
    return 2 if a < t else 3


def spaced_ticks(ticks: list[float], positions: list[float], ranks: list[int], gap: float) -> list[float]:
    """The ticks kept at least ``gap`` apart (in ``positions``, the ticks' places on the page), the
    lower ranks first and, within a rank, the nearer to 0: what a crowded log axis can label."""
    order = sorted(range(len(ticks)), key=lambda i: (ranks[i], abs(ticks[i])))
    kept: list[int] = []
    for i in order:
        if all(abs(positions[i] - positions[j]) >= gap for j in kept):
            kept.append(i)
    return sorted(ticks[i] for i in kept)


def every_kth(positions: list[float], widths: list[float], pad: float) -> int:
    """The smallest k for which every k-th of the labels at ``positions`` (ascending, on the page)
    with ``widths`` leaves ``pad`` between neighbours: how far a narrow panel's ticks thin."""
    n = len(positions)
    for k in range(1, max(n, 1) + 1):
        kept = range(0, n, k)
        if all(positions[j] - positions[i] >= (widths[i] + widths[j]) / 2 + pad for i, j in zip(kept, kept[1:])):
            return k
    return max(n, 1)


def fitting_x_ticks(ax, most: int = 3) -> None:
    """At most ``most`` + 1 nice x ticks, thinned when they are drawn until their labels do not
    overlap (four-digit counts on a narrow panel keep every other)."""
    from matplotlib.ticker import MaxNLocator

    class _Fitting(MaxNLocator):
        def __call__(self):
            ticks = [v for v in super().__call__() if self.axis.get_view_interval().min() - 1e-9
                     <= v <= self.axis.get_view_interval().max() + 1e-9]
            if len(ticks) < 2:
                return ticks
            x = self.axis.axes.transData.transform(np.column_stack([ticks, np.zeros(len(ticks))]))[:, 0]
            px = MIN_FONT_PT * self.axis.axes.figure.dpi / 72.0
            labels = self.axis.major.formatter.format_ticks(ticks)
            k = every_kth(list(x), [0.62 * px * len(s) for s in labels], 0.5 * px)
            return ticks[::k]

    ax.xaxis.set_major_locator(_Fitting(most))


def symlog_axis(ax, t: float, lo: float, hi: float) -> None:
    """A y axis linear within ``±t`` and logarithmic beyond, its ticks plain numbers, as many of
    :func:`symlog_ticks` as fit the axis's height when it is drawn (a short panel reaching 20 %
    labels 3 and 10 and 20 only where they do not overlap)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, Locator

    class _Spaced(Locator):
        def __call__(self):
            ticks = symlog_ticks(t, lo, hi)
            axes = self.axis.axes
            y = axes.transData.transform(np.column_stack([np.zeros(len(ticks)), ticks]))[:, 1]
            gap = 1.15 * MIN_FONT_PT * axes.figure.dpi / 72.0  # the house style's tick labels (STYLE)
            return spaced_ticks(ticks, list(y), [tick_rank(v, t) for v in ticks], gap)

    ax.set_yscale("symlog", linthresh=t, linscale=1.5)
    ax.yaxis.set_major_locator(_Spaced())
    ax.yaxis.set_minor_locator(FixedLocator([]))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
