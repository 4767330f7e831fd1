"""``harness analyze``: a results folder's report (``report.md``, figures embedded) and
``summary.json``, from :mod:`harness.analysis.load`'s findings and :mod:`harness.analysis.plot`'s figures.

Kept apart from both so that imports run one way: analysis (pure rules) <- plot (figures)
<- report (files).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from harness.analysis.conclude import conclusion_lines
from harness.analysis.findings import BARS, SUBJECT_AXIS, correlations, findings, pooled_agreement, summary_namer
from harness.analysis.load import ERROR, load_results, value_label
from harness.analysis.plot import caption, plot_results, scatter_note
from harness.analysis.rules import flat_line
from harness.errors import Status
from harness.store.layout import atomic_write_text, claim, figure_name, json_safe
from harness.sweep.grid import KEY_PATH


def _fmt(v, sd=math.nan, digits=2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    s = f"{v:.{digits}f}"
    return s + (f" ± {sd:.{digits}f}" if isinstance(sd, float) and math.isfinite(sd) else "")


#: Characters of a value that Markdown or HTML would read as markup, and what they become.
_MARKUP = {"&": "&amp;", "<": "&lt;", ">": "&gt;", "\\": "\\\\", "`": "\\`", "[": "\\[", "]": "\\]",
           "|": "\\|"}


def markdown_text(text) -> str:
    """A value taken from a table (a failure reason, a label, a setting) as inert Markdown
    text: no HTML (``<script>``, ``<img onerror=...>`` become text), no link, image, code
    span or table bar, and no newline that could start a heading of its own."""
    flat = " ".join(str(text).split())
    return "".join(_MARKUP.get(c, c) for c in flat)


def markdown_cell(text) -> str:
    """Text for a Markdown table cell (:func:`markdown_text`): a zip group's values
    ("3 | 0.7 | 1.5") keep their bars as text instead of splitting the row."""
    return markdown_text(text)


def code_text(text, in_table: bool = True) -> str:
    """A key path as a Markdown code span: no backtick or newline can close or leave it (what
    is inside a code span is never markup); in a table cell its bars are escaped, as a table
    would split on them even there."""
    flat = " ".join(str(text).split()).replace("`", "'")
    return "`" + (flat.replace("|", "\\|") if in_table else flat) + "`"


def _label(v) -> str:
    """A setting's value as inert Markdown text."""
    return markdown_text(value_label(v))


def _setting(f, v) -> str:
    """A setting of finding ``f`` by its readable name (the sweep's ``labels:``), as inert
    Markdown text; '–' for none."""
    return "–" if v is None else markdown_text(f.label(v))


def _group_text(group: dict) -> str:
    # A key path (letters, digits, dots, [n]) is no markup; anything else is escaped.
    return ", ".join(f"{k if KEY_PATH.fullmatch(str(k)) else markdown_text(k)} = {_label(v)}"
                     for k, v in group.items())


def figure_captions(results) -> dict[str, str]:
    """The line under each kind of figure: what its points and bars are (:func:`caption`)."""
    return {"paper": caption(results),
            "early": "One point per successful cell, coloured by setting; rho and p: Spearman's rank correlation "
                     "with mean |%E| over those cells, not corrected for the five statistics tested."}


@dataclass(frozen=True)
class Analysis:
    report: Path
    summary: Path
    figures: list[Path]
    page: Path | None = None


def _lowest(summary, column: str):
    """``(value, its mean)`` of the lowest finite ``column`` of a finding's summary, or Nones."""
    if column not in summary:
        return None, math.nan
    col = summary[column].astype(float)
    if not col.notna().any():
        return None, math.nan
    i = int(col.idxmin())
    return summary["value"].iloc[i], float(col.iloc[i])


def per_subject(found) -> list[str]:
    """The optimum of each setting per subject, side by side (a sweep over a list of scenes):
    by each subject's own mean |%E| and, where they carry targets, by the scale bars' (a
    measure every subject shares)."""
    rows = [f for f in found if SUBJECT_AXIS in f.group]
    if not rows:
        return []
    bars = any(BARS in f.summary for f in rows)
    lines = ["## Optimum per subject", "",
             "Does one optimum serve different calibration objects (seed 001, V)? Each row is one subject "
             "along one setting, the other settings fixed as named: the lowest mean |%E| of its own "
             "measurement (ok cells)" + (" and of its targets' scale bars (every cell whose bars measured)"
                                          if bars else "") + ".", "",
             "| setting | subject | other settings | lowest mean abs %E at | its mean abs %E | compromise picks | agree |"
             + (" lowest bars abs %E at | its bars abs %E |" if bars else ""),
             "|---|---|---|---|---|---|---|" + ("---|---|" if bars else "")]
    own: dict = {}
    shared: dict = {}
    for f in rows:
        others = {k: v for k, v in f.group.items() if k != SUBJECT_AXIS}
        key = (f.axis, tuple(sorted((k, str(v)) for k, v in others.items())))
        pick, best = _setting(f, f.compromise_value), _setting(f, f.lowest_error_value)
        line = (f"| {code_text(f.axis)} | {_label(f.group[SUBJECT_AXIS])} | {_group_text(others) or '–'} | "
                f"{best} | {_fmt(f.lowest_error, digits=3)} | {pick} | {({True: 'yes', False: 'no', None: '–'})[f.agrees]} |")
        if f.lowest_error_value is not None:
            own.setdefault(key, set()).add(best)
        if bars:
            value, error = _lowest(f.summary, BARS)
            line += f" {_setting(f, value)} | {_fmt(error, digits=3)} |"
            if value is not None:
                shared.setdefault(key, set()).add(_setting(f, value))
        lines.append(line)
    unmeasured = sorted({_label(f.group[SUBJECT_AXIS]) for f in rows if f.lowest_error_value is None})
    lines += ["", f"- One optimum of their own mean |%E| for every measured subject: "
                  f"**{'yes' if own and all(len(v) == 1 for v in own.values()) else 'no'}**"
              + (f" (no ok cell: {', '.join(unmeasured)})" if unmeasured else "") + "."]
    if bars:
        lines.append(f"- One optimum of the scale bars for every subject: "
                     f"**{'yes' if shared and all(len(v) == 1 for v in shared.values()) else 'no'}**.")
    return lines + [""]


def _seed_lines(f) -> list[str]:
    """Each seed's own verdict of the rule, and the rate with its interval and chance."""
    a = pooled_agreement(f.per_seed)
    if not a.compared:
        return []
    picks = "; ".join(f"seed {v.seed}: {_setting(f, v.compromise_value)} vs {_setting(f, v.lowest_error_value)}"
                      for v in f.per_seed)
    return [f"- Seed by seed (the rule on each seed's own first-three statistics against that seed's lowest "
            f"error): agrees on {a.agree} of {a.compared} (Wilson 95 % interval {100 * a.low:.0f}-{100 * a.high:.0f} %;"
            f" a pick at random would agree {100 * a.chance:.0f} % of the time). Rule vs lowest: {picks}."]


def _effect_lines(f) -> list[str]:
    """Whether the setting changes the error beyond the seeds' scatter (Friedman, by permutation)."""
    e = f.effect
    left = (f"; left out, a seed failed there: {', '.join(_setting(f, v) for v in f.effect_left_out)}"
            if f.effect_left_out else "")
    left += (f"; left out, not run on every seed: {', '.join(_setting(f, v) for v in f.effect_not_run)}"
             if f.effect_not_run else "")
    if e is None:
        return [f"- Does the setting change the error beyond the seeds' scatter? Not testable here (it needs "
                f"2 seeds measured at 3 settings or more{left})."]
    how = (f"exact, over all {e.permutations:,} arrangements" if e.method == "exact"
           else f"{e.permutations:,} seeded random arrangements")
    verdict = ("the settings differ" if e.p_value < 0.05 else
               "no difference between the settings is shown beyond the seeds' scatter")
    return [f"- Does the setting change the error beyond the seeds' scatter? Friedman's test over the "
            f"{e.n_settings} settings measured on all {e.n_seeds} seeds (seeds as blocks{left}): chi-square "
            f"{e.statistic:.2f}, permutation p = {e.p_value:.3g} ({how}): {verdict} at the 5 % level."]


def short_summary(summary_file: Path) -> list[str]:
    """What ``harness analyze`` prints: the counts and, per axis, the lowest error, the rule's
    pick and whether the settings differ beyond the seeds' scatter (the rest is in the report)."""
    data = json.loads(Path(summary_file).read_text())
    lines = [f"{data['sweep']}: {data['cells']} cells, {data['ok']} ok, {data['failed']} failed; seeds {data['seeds']}"]
    for a in data["axes"]:
        name = summary_namer(a)  # by the sweep's labels: (a summary.json may predate them)
        group = ", ".join(f"{k} = {value_label(v)}" for k, v in (a.get("group") or {}).items())
        best = a.get("lowest_error_value")
        err = a.get("lowest_error")
        rule = a.get("compromise_value")
        verdict = {True: "agrees", False: "disagrees", None: "cannot be compared"}[a.get("agrees")]
        effect = a.get("setting_effect") or {}
        p = effect.get("p_value")
        lines.append(f"  {a['axis']}{f' ({group})' if group else ''}: lowest mean |%E| at "
                     f"{name(best)}"
                     f"{f' ({err:.3f} %)' if isinstance(err, (int, float)) and math.isfinite(err) else ''}; "
                     f"the rule picks {name(rule)} ({verdict})"
                     + (f"; settings differ beyond the seeds' scatter: {'yes' if p < 0.05 else 'not shown'} "
                        f"(Friedman p = {p:.2g})" if isinstance(p, (int, float)) else "")
                     + (f"; not shown worse than the best: {len(c['equivalent'])} of {len(c['adjusted_p']) + 1}"
                        if (c := a.get("conclusion")) else ""))
    return lines


def analysis_dir(results, out: Path | None = None) -> Path:
    """The analysis folder of ``results`` (``analysis``, or ``analysis-dense``), claimed: the one
    place its report and its figures go, whichever command makes them."""
    default = results.directory / ("analysis" if results.points == "sparse" else f"analysis-{results.points}")
    return claim(Path(out or default), "analysis")


def plot_figures(directory: Path, out: Path | None = None, points: str = "sparse") -> list[Path]:
    """What ``harness plot`` does: every figure, into the analysis folder's ``figures/`` (or ``out``)."""
    results = load_results(directory, points)
    return plot_results(results, Path(out) if out else analysis_dir(results) / "figures")


def analyze(directory: Path, out: Path | None = None, points: str = "sparse") -> Analysis:
    """Write ``report.md`` (figures embedded) and ``summary.json`` for a results folder, ranking
    by the measurement on ``points`` (``sparse``, or ``dense``: the dense stage's cloud; its
    default folder is then ``analysis-dense``)."""
    results = load_results(directory, points)
    out = analysis_dir(results, out)
    figures = plot_results(results, out / "figures")
    found = findings(results)
    corr = correlations(results.table)
    t = results.table
    n_ok = int((t["status"] == Status.OK).sum())
    lines = _overview(results, points, n_ok)
    captions = figure_captions(results)
    for f in found:
        lines += _axis_section(f, out, figures, lines, captions, scatter_note(t))
    lines += per_subject(found)
    for fig in figures:
        if fig.suffix == ".png" and fig.stem.startswith("heatmap_"):
            lines += [f"![mean |%E| heat map](figures/{fig.name})", ""]
    lines += _correlation_section(corr)
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines))
    from harness.analysis.html import write_page
    from harness.analysis.viewer import cell_views

    page = write_page(results, report, out, cell_views(t, results.directory / "resolved.json", results.directory, out))
    summary = out / "summary.json"
    atomic_write_text(summary, json.dumps(json_safe({
        "sweep": results.sweep.name, "cells": len(t), "ok": n_ok, "failed": len(t) - n_ok,
        "seeds": list(results.sweep.seeds), "axes": [f.to_json() for f in found],
        "spearman": corr}), indent=1, sort_keys=True))
    return Analysis(report, summary, figures, page)


def _overview(results, points: str, n_ok: int) -> list[str]:
    """The report's title, what its numbers are, and the failures by stage and reason."""
    t = results.table
    lines = [f"# Analysis of sweep {code_text(results.sweep.name, in_table=False)}", "",
             f"{len(t)} cells, {n_ok} ok, {len(t) - n_ok} failed; seeds {list(results.sweep.seeds)}. "
             f"Mean |%E| is the mean absolute percent length error of a cell (reference length "
             f"excluded), averaged over the seeds whose reconstruction succeeded (± sd across seeds), "
             f"measured on the {points} points"
             + (" (the dense stage's cloud)" if points == "dense" else " (the SfM model)")
             + ". Early statistics are those of the first three images.", ""]
    lines += _search_note(results.directory)
    if len(t) - n_ok:
        fails = t[t["status"] != Status.OK].groupby(["failure_stage", "failure_reason"]).size()
        lines += ["Failures:", ""] + [f"- {n} × {markdown_text(stage)}: {markdown_text(reason)}"
                                      for (stage, reason), n in fails.items()] + [""]
    return lines


def _search_note(directory: Path) -> list[str]:
    """What a search left out, where the table was made by ``harness sweep --search race|tpe``."""
    from harness.analysis.search import SEARCH_FILE
    from harness.errors import ConfigError
    from harness.userfiles import read_bounded

    if not (Path(directory) / SEARCH_FILE).exists():
        return []
    try:
        doc = json.loads(read_bounded(Path(directory) / SEARCH_FILE, 1 << 20))
        cells, grid, stop = int(doc["cells"]), int(doc["grid_cells"]), str(doc["stop_reason"])
        if doc.get("search") == "tpe":
            best = str(doc["best"])
            return [f"This table was made by a TPE search (`{SEARCH_FILE}`): {cells} of the grid's {grid} cells, "
                    f"every seed of each setting it chose; it stopped ({markdown_text(stop)}) with "
                    f"{markdown_text(best)} the lowest mean error of those measured. The settings it never chose "
                    "have no rows: the tables and tests below speak of the measured ones only.", ""]
        survivors = [str(x) for x in doc["survivors"]]
    except (ConfigError, OSError, ValueError, KeyError, TypeError):
        return []
    return [f"This table was made by a race (`{SEARCH_FILE}`): {cells} of the grid's {grid} cells; it stopped "
            f"({markdown_text(stop)}) with {len(survivors)} setting(s) not shown worse than the best: "
            f"{markdown_text('; '.join(survivors))}. The settings it dropped ran fewer seeds, so the equivalence set "
            "below leaves them out (as shown worse or failed), and their rows are fewer.", ""]


def _axis_section(f, out: Path, figures: list[Path], before: list[str], captions: dict,
                  scatter: str) -> list[str]:
    """One swept axis: its table, the rules' picks and verdict, the seeds' verdicts, the
    settings' effect and its figures (each figure once in the report, ``before`` holding what
    came earlier)."""
    title = f"## {code_text(f.axis, in_table=False)}" + (f" ({_group_text(f.group)})" if f.group else "")
    lines = [title, "", "| value | ok / cells | mean abs %E | % matched | % inliers | features |",
             "|---|---|---|---|---|---|"]
    for _, r in f.summary.iterrows():
        lines.append(f"| {markdown_text(r['label'])} | {r['n_ok']} / {r['n_cells']} | {_fmt(r.get(ERROR), r.get(ERROR + '_sd'), 3)} | "
                     f"{_fmt(r.get('first3_pct_matched'), r.get('first3_pct_matched_sd'), 1)} | "
                     f"{_fmt(r.get('first3_pct_inliers'), r.get('first3_pct_inliers_sd'), 1)} | "
                     f"{_fmt(r.get('first3_features'), r.get('first3_features_sd'), 0)} |")
    verdict = {True: "**agree**", False: "**disagree**", None: "cannot be compared"}[f.agrees]
    if f.compromise_value is None and flat_line(f.summary.get("first3_pct_inliers", [])):
        verdict += (" (first-three percent inliers is the same at every setting: this axis acts after the "
                    "first three images are matched, so the rule has no peak to point at)")
    lines += ["",
              f"- Lowest mean |%E|: {_setting(f, f.lowest_error_value)} ({_fmt(f.lowest_error, digits=3)} %).",
              f"- Peaks of first-three % inliers: {', '.join(_setting(f, v) for v in f.inlier_peaks) or '–'};"
              f" highest at {_setting(f, f.highest_inlier_value)}.",
              f"- Compromise rule picks {_setting(f, f.compromise_value)}"
              f" (mean |%E| {_fmt(f.error_at_compromise, digits=3)} %): the rule and the lowest error {verdict}"
              + (f", {f.error_difference:+.3f} percentage points." if math.isfinite(f.error_difference) else "."),
              *_seed_lines(f), *_effect_lines(f), *conclusion_lines(f.conclusion, lambda v: _setting(f, v), scatter=scatter), ""]
    shown = "\n".join(before)
    for kind, what in (("paper", "the paper's comparison"), ("early", "early statistics against the error")):
        fig = out / "figures" / f"{figure_name(kind, f.column)}.png"
        if fig in figures and f"figures/{fig.name}" not in shown + "\n".join(lines):
            lines += [f"![{what} along {markdown_text(f.axis)}](figures/{fig.name})", "",
                      f"*{markdown_text(captions[kind])}*", ""]
    lines.append("")
    return lines


def _correlation_section(corr: list[dict]) -> list[str]:
    lines = ["## Spearman rank correlation with mean |%E| (successful cells)", "",
             "| statistic | rho | p | cells |", "|---|---|---|---|"]
    for c in corr:
        lines.append(f"| {c['statistic']} | {_fmt(c['rho'], digits=3)} | {_fmt(c['p_value'], digits=3)} | {c['n_cells']} |")
    return lines + ["", "A negative rho means the statistic rises as the error falls. With few cells the "
                    "p-values are weak evidence; they are not corrected for the several statistics tested.", ""]
