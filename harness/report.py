"""``harness analyze``: a results folder's report (``report.md``, figures embedded) and
``summary.json``, from :mod:`harness.analysis`'s findings and :mod:`harness.plot`'s figures.

Kept apart from both so that imports run one way: analysis (pure rules) <- plot (figures)
<- report (files).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from .analysis import ERROR, _jsonable, correlations, findings, load_results, value_label
from .layout import atomic_write_text, claim, figure_name
from .plot import plot_results


def _fmt(v, sd=math.nan, digits=2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    s = f"{v:.{digits}f}"
    return s + (f" ± {sd:.{digits}f}" if isinstance(sd, float) and math.isfinite(sd) else "")


def _group_text(group: dict) -> str:
    return ", ".join(f"{k} = {value_label(v)}" for k, v in group.items())


@dataclass(frozen=True)
class Analysis:
    report: Path
    summary: Path
    figures: list[Path]


def analyze(directory: Path, out: Path | None = None) -> Analysis:
    """Write ``report.md`` (figures embedded) and ``summary.json`` for a results folder."""
    results = load_results(directory)
    out = claim(Path(out or results.directory / "analysis"), "analysis")
    figures = plot_results(results, out / "figures")
    found = findings(results)
    corr = correlations(results.table)
    t = results.table
    n_ok = int((t["status"] == "ok").sum())
    lines = [f"# Analysis of sweep `{results.sweep.name}`", "",
             f"{len(t)} cells, {n_ok} ok, {len(t) - n_ok} failed; seeds {list(results.sweep.seeds)}. "
             f"Mean |%E| is the mean absolute percent length error of a cell (reference length "
             f"excluded), averaged over the seeds whose reconstruction succeeded (± sd across seeds). "
             f"Early statistics are those of the first three images.", ""]
    if len(t) - n_ok:
        fails = t[t["status"] != "ok"].groupby(["failure_stage", "failure_reason"]).size()
        lines += ["Failures:", ""] + [f"- {n} × {stage}: {reason}" for (stage, reason), n in fails.items()] + [""]
    for f in found:
        title = f"## `{f.axis}`" + (f" ({_group_text(f.group)})" if f.group else "")
        lines += [title, "", "| value | ok / cells | mean abs %E | % matched | % inliers | features |",
                  "|---|---|---|---|---|---|"]
        for _, r in f.summary.iterrows():
            lines.append(f"| {r['label']} | {r['n_ok']} / {r['n_cells']} | {_fmt(r.get(ERROR), r.get(ERROR + '_sd'), 3)} | "
                         f"{_fmt(r.get('first3_pct_matched'), r.get('first3_pct_matched_sd'), 1)} | "
                         f"{_fmt(r.get('first3_pct_inliers'), r.get('first3_pct_inliers_sd'), 1)} | "
                         f"{_fmt(r.get('first3_features'), r.get('first3_features_sd'), 0)} |")
        verdict = {True: "**agree**", False: "**disagree**", None: "cannot be compared"}[f.agrees]
        lines += ["",
                  f"- Lowest mean |%E|: {value_label(f.lowest_error_value) if f.lowest_error_value is not None else '–'}"
                  f" ({_fmt(f.lowest_error, digits=3)} %).",
                  f"- Peaks of first-three % inliers: {', '.join(value_label(v) for v in f.inlier_peaks) or '–'};"
                  f" highest at {value_label(f.highest_inlier_value) if f.highest_inlier_value is not None else '–'}.",
                  f"- Compromise rule picks {value_label(f.compromise_value) if f.compromise_value is not None else '–'}"
                  f" (mean |%E| {_fmt(f.error_at_compromise, digits=3)} %): the rule and the lowest error {verdict}"
                  + (f", {f.error_difference:+.3f} percentage points." if math.isfinite(f.error_difference) else "."),
                  ""]
        for kind in ("errors", "matching", "features"):
            fig = out / "figures" / f"{figure_name(kind, f.column)}.png"
            if fig in figures and f"figures/{fig.name}" not in "\n".join(lines):
                lines.append(f"![{kind} against {f.axis}](figures/{fig.name})")
        lines.append("")
    for fig in figures:
        if fig.suffix == ".png" and fig.stem.startswith("heatmap_"):
            lines += [f"![mean |%E| heat map](figures/{fig.name})", ""]
    lines += ["## Spearman rank correlation with mean |%E| (successful cells)", "",
              "| statistic | rho | p | cells |", "|---|---|---|---|"]
    for c in corr:
        lines.append(f"| {c['statistic']} | {_fmt(c['rho'], digits=3)} | {_fmt(c['p_value'], digits=3)} | {c['n_cells']} |")
    lines += ["", "A negative rho means the statistic rises as the error falls. With few cells the "
              "p-values are weak evidence; they are not corrected for the several statistics tested.", ""]
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines))
    summary = out / "summary.json"
    atomic_write_text(summary, json.dumps(_jsonable({
        "sweep": results.sweep.name, "cells": len(t), "ok": n_ok, "failed": len(t) - n_ok,
        "seeds": list(results.sweep.seeds), "axes": [f.to_json() for f in found],
        "spearman": corr}), indent=1, sort_keys=True))
    return Analysis(report, summary, figures)
