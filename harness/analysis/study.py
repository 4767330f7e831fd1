"""The agreement study (issue 4, paper Sec. IV.B): does the cheap advisor pick the setting that a
full sweep finds has the lowest length error?

:func:`main` runs (or resumes) a preprocessing sweep, analyses it, runs the advisor on the
first three images of every seed's capture, and writes ``study.md`` and ``study.json`` beside
the results: each seed's pick, whether it is the lowest-error setting (over the mean of the
seeds and for that seed alone), the rank of the pick by error, and how much more error it has.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from harness.analysis.advise import advise, candidates, list_images
from harness.analysis.findings import findings
from harness.analysis.load import ERROR, load_results
from harness.analysis.report import analyze
from harness.analysis.rules import lowest_error
from harness.engine.schedule import Options, run_sweep
from harness.errors import ConfigError, Status
from harness.render.capture import make_capture
from harness.store.layout import Layout, atomic_write_text, images_dir, json_safe
from harness.sweep.grid import Sweep


@dataclass(frozen=True)
class StudyResult:
    report: Path
    summary: Path
    data: dict


def check(sweep: Sweep) -> None:
    """The study compares preprocessing settings at one capture; refuse anything else."""
    other = [a.path for a in sweep.axes if not a.path.startswith("preprocess")]
    pre = [a.path for a in sweep.axes if a.path.startswith("preprocess")]
    problems = []
    if other:
        problems.append(f"{sweep.source}: the study sweeps preprocessing only; remove the axes {other}")
    if len(pre) != 1:
        problems.append(f"{sweep.source}: the study needs exactly one swept preprocessing parameter, got {pre}")
    if problems:
        raise ConfigError(problems)


def main(sweep: Sweep, layout: Layout, opts: Options | None = None) -> StudyResult:
    check(sweep)
    run_sweep(sweep, layout, opts or Options())
    analysis = analyze(layout.results)
    results = load_results(layout.results)
    (finding,) = findings(results)
    table = results.table
    axis = results.axes[0]
    cands = candidates(sweep)
    by_value = finding.summary.set_index("value")
    best_value, best_error = finding.lowest_error_value, finding.lowest_error
    order = by_value[ERROR].rank(method="min")

    seeds = []
    for seed in sweep.seeds:
        cell = next(c for c in sweep.cells if c.config.seed == seed)
        cap = make_capture(layout, cell.config.scene, cell.config.capture, seed)
        advice = advise(list_images(images_dir(cap.path)), cands, cell.config.reconstruction,
                        layout.results / "advice" / f"seed_{seed}", overlap_views=6,
                        angle_step=cell.config.capture.angle_step, seed=seed)
        pick = advice.pick.value if advice.pick else None
        own = table[(table["seed"] == seed)].copy()
        own = own.set_index(own[axis.column]).reindex(list(axis.values))
        i = lowest_error(own[ERROR].where(own["status"] == Status.OK))
        own_best = axis.values[i] if i is not None else None
        err_pick = float(by_value.loc[pick, ERROR]) if pick is not None else math.nan
        own_err_pick = float(own.loc[pick, ERROR]) if pick is not None and own.loc[pick, "status"] == Status.OK else math.nan
        seeds.append({
            "seed": seed, "advisor_pick": pick, "advisor_seconds": advice.seconds,
            "highest_inliers": advice.highest.value if advice.highest else None,
            "matches_lowest_mean_error": pick == best_value,
            "error_at_pick_mean_over_seeds": err_pick,
            "rank_of_pick_by_mean_error": float(order.loc[pick]) if pick is not None else math.nan,
            "excess_error_pp": err_pick - best_error,
            "lowest_error_this_seed": own_best,
            "matches_lowest_error_this_seed": pick == own_best,
            "error_at_pick_this_seed": own_err_pick,
            "overlap_prompt_k": advice.overlap.prompt_k if advice.overlap else None,
        })
    data = json_safe({
        "sweep": sweep.name, "axis": axis.path, "values": list(axis.values),
        "lowest_mean_error_value": best_value, "lowest_mean_error": best_error,
        "sweep_compromise_value": finding.compromise_value, "sweep_compromise_agrees": finding.agrees,
        "seeds": seeds,
        "advisor_agrees_on": sum(s["matches_lowest_mean_error"] for s in seeds),
        "n_seeds": len(seeds),
        "mean_excess_error_pp": float(pd.Series([s["excess_error_pp"] for s in seeds]).mean()),
    })
    report = layout.results / "study.md"
    atomic_write_text(report, _markdown(data, finding, analysis.report))
    summary = layout.results / "study.json"
    atomic_write_text(summary, json.dumps(data, indent=1, sort_keys=True))
    return StudyResult(report, summary, data)


def _markdown(d: dict, finding, analysis_report: Path) -> str:
    from harness.analysis.report import _setting, code_text

    def lab(v):  # by the sweep's labels: where it has them
        return _setting(finding, v)

    lines = [f"# Agreement study: {code_text(d['sweep'], False)}, axis {code_text(d['axis'], False)}", "",
             f"Lowest mean |%E| over {d['n_seeds']} seeds: **{lab(d['lowest_mean_error_value'])}** "
             f"({d['lowest_mean_error']:.3f} %). The compromise rule on the sweep's own first-three statistics "
             f"(averaged over seeds) picks {lab(d['sweep_compromise_value'])}.", "",
             "| seed | advisor pick | = lowest mean error? | rank by error | excess error (pp) | lowest this seed | = ? |",
             "|---|---|---|---|---|---|---|"]
    for s in d["seeds"]:
        lines.append(f"| {s['seed']} | {lab(s['advisor_pick'])} | {'yes' if s['matches_lowest_mean_error'] else 'no'} | "
                     f"{s['rank_of_pick_by_mean_error']:.0f} of {len(d['values'])} | {s['excess_error_pp']:+.3f} | "
                     f"{lab(s['lowest_error_this_seed'])} | {'yes' if s['matches_lowest_error_this_seed'] else 'no'} |")
    lines += ["", f"The advisor (first three images, no mapping) picked the lowest-error setting on "
              f"{d['advisor_agrees_on']} of {d['n_seeds']} seeds; on average its pick has "
              f"{d['mean_excess_error_pp']:+.3f} percentage points more mean |%E| than the best setting.",
              "", f"Full analysis: [{analysis_report.relative_to(analysis_report.parents[1])}]"
              f"({analysis_report.relative_to(analysis_report.parents[1])})", ""]
    return "\n".join(lines)
