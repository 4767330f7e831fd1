"""An axis's conclusion from its trials x settings error matrix (:mod:`harness.analysis.resolve`):
the equivalence set, the detectable difference and the trials the best two need, the trend of an
ordered axis, and the rule's regret, as plain JSON for the summary and the report."""

from __future__ import annotations

import math

import numpy as np

from harness.analysis.resolve import ALPHA, POWER, equivalence_set, page_trend, regret, resolution
from harness.store.layout import json_safe


def conclude(values: list, matrix: np.ndarray, ordered: bool, picks_by_seed: dict,
             every: tuple[list, np.ndarray, np.ndarray] | None = None) -> dict | None:
    """What the trials (rows of ``matrix``, the seeds in order) can conclude about the settings
    ``values`` (its columns, those measured on every trial); ``picks_by_seed``: the rule's pick on
    each seed's own statistics, in the seeds' order; ``every``: the settings, errors and failed
    cells over every setting (:func:`harness.analysis.findings.every_setting`), so that the rule's
    regret charges a pick that failed instead of leaving its trial out (default: ``matrix``, no
    failures). None below 2 trials or 2 settings."""
    m = np.asarray(matrix, float)
    if m.ndim != 2 or m.shape[0] < 2 or m.shape[1] < 2:
        return None
    eq = equivalence_set(m)
    if eq is None:
        return None
    res = resolution(m, eq)
    out = {"trials": int(m.shape[0]), "alpha": ALPHA, "power": POWER, "correction": "Holm",
           "test": "one-sided paired t-test against the best, over the trials",
           "best": values[eq.best], "best_mean": float(m[:, eq.best].mean()),
           "equivalent": [values[j] for j in eq.members],
           "adjusted_p": {str(values[j]): eq.adjusted_p[j] for j in range(len(values)) if j != eq.best},
           "runner_up": values[res.runner_up] if res.runner_up is not None else None,
           "difference_to_runner_up": res.difference, "difference_sd": res.sd,
           "detectable_difference": res.detectable, "trials_needed": res.trials_needed}
    if ordered:
        trend = page_trend(m)
        out["trend"] = {"test": "Page's L", "L": trend[0], "p": trend[1]} if trend else None
    all_values, errors, failed = every if every is not None else (values, m, np.zeros(m.shape, bool))
    index = {v: j for j, v in enumerate(all_values)}
    picks = [index.get(p) for p in picks_by_seed.values()]
    members = tuple(index[values[j]] for j in eq.members if values[j] in index)
    r = regret(errors, picks, members, failed) if any(p is not None for p in picks) else None
    out["rule_regret"] = None if r is None else {
        "mean": r.mean, "low": r.low, "high": r.high, "random": r.random, "in_equivalence": r.in_equivalence,
        "trials": r.trials, "failed": r.failed}
    return json_safe(out)


def _num(x) -> float:
    """A number of the JSON form (where NaN became null) back as a float."""
    return float(x) if isinstance(x, (int, float)) else math.nan


def conclusion_lines(c: dict | None, label, unit: str = "percentage points",
                     scatter: str = "the seeds share renders: a lab's independent trials scatter more") -> list[str]:
    """The report's lines for a conclusion (``label``: a value's text; ``scatter``: what the seeds are
    as trials, :func:`harness.analysis.plot.scatter_note`)."""
    if not c:
        return []
    eq = c["equivalent"]
    lines = [f"- What the {c['trials']} trials can conclude (one-sided paired t-tests against the best, Holm-"
             f"corrected, 5 %): the best is {label(c['best'])} ({c['best_mean']:.3f} %); not shown worse than it: "
             f"{', '.join(label(v) for v in eq)} ({len(eq)} setting{'s' if len(eq) != 1 else ''})."]
    d, det, need = _num(c["difference_to_runner_up"]), _num(c["detectable_difference"]), c["trials_needed"]
    if c["runner_up"] is not None and math.isfinite(d):
        lines.append(f"- Resolution: these trials would detect a true difference of "
                     f"{det:.3f} {unit} at 80 % power (paired sd of the best two: {_num(c['difference_sd']):.3f}); "
                     f"the observed {d:+.3f} between {label(c['best'])} and {label(c['runner_up'])} needs "
                     + (f"about {need} trials to be detected" if need else "more than 10,000 trials (or has no scatter)")
                     + f" ({scatter}).")
    t = c.get("trend")
    if t:
        lines.append(f"- Trend along the axis (Page's L over the trials, either direction): L = {_num(t['L']):.0f}, "
                     f"p = {_num(t['p']):.3g}.")
    r = c.get("rule_regret")
    if r:
        low, high = _num(r["low"]), _num(r["high"])
        interval = f" (95 % interval {low:+.3f} to {high:+.3f})" if math.isfinite(low) else ""
        lines.append(f"- The rule's picks cost {_num(r['mean']):+.3f} {unit} of error over each trial's best{interval}, "
                     f"against {_num(r['random']):+.3f} for a pick at random; the pick is among the settings not shown "
                     f"worse on {r['in_equivalence']} of {r['trials']} trials"
                     + (f" (its pick failed on {r['failed']}, charged that trial's worst setting that did not)"
                        if r.get("failed") else "")
                     + (f" (on the other {c['trials'] - r['trials']} the rule picked a setting not run there, or none)"
                        if r["trials"] < c["trials"] else "") + ".")
    return lines
