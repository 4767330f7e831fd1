"""How often the paper's early-inlier rule picks the lowest-error setting, seed by seed, over
the analyses of several sweeps pooled (``harness evaluate agreement ANALYSIS...``, issue 13).

Each ANALYSIS is a ``summary.json`` that ``harness analyze`` wrote, or the folder holding it
(``analysis-dense/`` for a sweep measured on the dense cloud). Every axis of every analysis
contributes one trial per seed: the compromise rule applied to that seed's own first-three
statistics, against that seed's own lowest mean |%E| (``per_seed`` in the summary). The result
is a Markdown table of the trials and the pooled rate with its Wilson 95 % interval, beside the
rate a pick at random would reach. Seeds that share their renders are not independent draws of
a rig: the interval is the binomial one of the trials as run. A summary is read as bounded
JSON; only its text and numbers are used, shown as inert Markdown.
"""

from __future__ import annotations

import json
from pathlib import Path

from harness.analysis.findings import SeedVerdict, pooled_agreement, summary_namer
from harness.analysis.load import value_label
from harness.analysis.report import code_text, markdown_cell
from harness.errors import ConfigError

#: A summary.json larger than this is not one `harness analyze` wrote.
MAX_SUMMARY_BYTES = 64 * 2**20


def _label(v, name=value_label) -> str:
    """A setting as a table cell, named by ``name`` (an axis's :func:`summary_namer`)."""
    return "–" if v is None else markdown_cell(name(v))


def _folder(path: Path) -> str:
    """The results folder an analysis belongs to (three sweeps are all called `transfer`)."""
    f = path if path.is_dir() else path.parent
    return f.parent.name if f.name.startswith("analysis") else f.name


def read(path: Path) -> dict:
    """The summary at ``path`` (a file, or the folder holding ``summary.json``), as data."""
    from harness.userfiles import read_bounded

    f = path / "summary.json" if path.is_dir() else path
    if not f.is_file():
        raise ConfigError([f"{f}: not found; run `harness analyze` on the results folder first"])
    try:
        data = json.loads(read_bounded(f, MAX_SUMMARY_BYTES, "an analysis summary"))
    except (ValueError, RecursionError) as exc:
        raise ConfigError([f"{f}: not JSON ({' '.join(str(exc).split())[:120]})"]) from None
    if not isinstance(data, dict) or not isinstance(data.get("axes"), list) or "cells" not in data:
        raise ConfigError([f"{f}: not a summary.json written by `harness analyze` (it has a list of axes and "
                           "a count of cells)"])
    return data


def verdicts_of(f: Path, axis) -> list[SeedVerdict]:
    if not isinstance(axis, dict) or "per_seed" not in axis:
        raise ConfigError([f"{f}: written before per-seed verdicts; run `harness analyze` again"])
    try:
        found = [SeedVerdict(**d) for d in axis["per_seed"]]
    except TypeError as exc:
        raise ConfigError([f"{f}: axis {str(axis.get('axis'))[:80]!r}: a per_seed entry is not a verdict "
                           f"({' '.join(str(exc).split())[:120]})"]) from None
    if any(v.agrees not in (True, False, None) or isinstance(v.agrees, int) and not isinstance(v.agrees, bool)
           for v in found):
        raise ConfigError([f"{f}: axis {str(axis.get('axis'))[:80]!r}: a per_seed entry's 'agrees' is not "
                           "true, false or null"])
    return found


def table(paths: list[Path]) -> str:
    """The trials of every analysis in ``paths`` and the pooled rate, as Markdown."""
    lines = ["| results | sweep | axis | seed | rule picks | lowest error at | agree |", "|---|---|---|---|---|---|---|"]
    verdicts = []
    for path in map(Path, paths):
        data = read(path)
        for axis in data["axes"]:
            found = verdicts_of(path, axis)
            group = axis.get("group") or {}
            group = group if isinstance(group, dict) else {}
            # A code span: what is inside is never markup (code_text keeps it closed).
            name = code_text(str(axis.get("axis")) + (
                " (" + ", ".join(f"{k} = {value_label(v)}" for k, v in group.items()) + ")" if group else ""))
            name_of = summary_namer(axis)
            for v in found:
                verdicts.append(v)
                agree = "yes" if v.agrees is True else "no" if v.agrees is False else "–"
                lines.append(f"| {markdown_cell(_folder(path))} | {markdown_cell(data.get('sweep'))} | {name} | {v.seed} | "
                             f"{_label(v.compromise_value, name_of)} | {_label(v.lowest_error_value, name_of)} | {agree} |")
    a = pooled_agreement(verdicts)
    if a.compared:
        lines += ["", f"The rule picked the lowest-error setting in **{a.agree} of {a.compared}** trials "
                      f"({100 * a.rate:.0f} %, Wilson 95 % interval {100 * a.low:.0f}-{100 * a.high:.0f} %); "
                      f"a pick at random among the settings the rule chose from would agree {100 * a.chance:.0f} % of the time."]
    else:
        lines += ["", "No trial could be compared (no seed had both an ok cell and a finite percent inliers)."]
    return "\n".join(lines) + "\n"
