"""Early rules scored out of sample over results folders (``harness evaluate rules RESULTS...``,
issue 32).

Every trial (seed) of every swept axis of each results folder is a case
(:mod:`harness.analysis.predictors`): each rule picks a setting from that seed's first-three
statistics, and the pick is scored by its regret against the trial's lowest error, normalised
by a random pick's, and by the full grid's equivalence set. Then leave one sweep out, and leave
one subject out: the rule that did best on the rest is applied to the one held out and compared
with the paper's rule there. Twice: over every trial with the rules that read the paper's
counts, and over the trials whose tables hold the first images' geometry (recorded by the
cells, or joined from ``early_geometry.csv``, which ``scripts/early_geometry.py`` makes from an
older table's cell databases) with every rule. Every file is read as data.
"""

from __future__ import annotations

import dataclasses
import io
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from harness.analysis.findings import ERROR, SUBJECT_AXIS
from harness.analysis.load import committed_points, groups, load_results, value_key
from harness.analysis.predictors import COUNT_RULES, RULES, STATISTICS, Case, evaluate, has_geometry, leave_one_out
from harness.analysis.report import markdown_cell
from harness.analysis.resolve import equivalence_set
from harness.errors import ConfigError, Status
from harness.pipeline.early_geometry import COLUMNS as GEOMETRY
from harness.userfiles import read_bounded

#: The first images' geometry of an older table's cells, beside it (scripts/early_geometry.py).
GEOMETRY_FILE = "early_geometry.csv"


def subject_of(folder: Path, sub) -> str:
    """The subject of a group of cells: the scene's label where the sweep lists scenes (the
    shipped paper scenes' "-paper" dropped: cuboid-paper is the cuboid), else its type; a folder
    that kept no sweep file (its grid.json is enough to analyse it) is a subject of its own."""
    if "scene" in sub.columns and sub["scene"].nunique() == 1:
        return str(sub["scene"].iloc[0]).removesuffix("-paper")
    import yaml

    if not (folder / "sweep.yaml").exists():
        return f"{folder.name} (no sweep.yaml: subject unknown)"
    try:
        scene = yaml.safe_load(read_bounded(folder / "sweep.yaml", what="a sweep file"))
    except yaml.YAMLError:
        raise ConfigError([f"{folder / 'sweep.yaml'}: not YAML"]) from None
    scene = scene.get("scene", {}) if isinstance(scene, dict) else {}
    return str(scene.get("type") or scene.get("label")) if isinstance(scene, dict) else str(scene)


def _number(row: dict | None, name: str) -> float:
    try:
        return float(row[name]) if row is not None and name in row else math.nan
    except (TypeError, ValueError):
        return math.nan


def _error(row: dict | None) -> float:
    """A cell's mean |%E|, NaN where it failed (or was not run)."""
    return _number(row, ERROR) if row is not None and row.get("status") == Status.OK else math.nan


def with_geometry(results):
    """The table with the first images' geometry from scripts/early_geometry.py's file joined in
    by cell, where the table (made before the cell recorded it) lacks those columns."""
    extra = results.directory / GEOMETRY_FILE
    missing = [c for c in GEOMETRY if c not in results.table.columns]
    if not missing or not extra.exists():
        return results
    try:
        geometry = pd.read_csv(io.BytesIO(read_bounded(extra, 16 << 20, "early_geometry.csv")))[["cell_id", *missing]]
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError, KeyError) as exc:
        raise ConfigError([f"{extra}: not scripts/early_geometry.py's table ({' '.join(str(exc).split())[:120]})"]) from None
    if geometry["cell_id"].duplicated().any():
        raise ConfigError([f"{extra}: a cell has more than one row"])
    for column in missing:
        geometry[column] = pd.to_numeric(geometry[column], errors="coerce")  # a figure or nothing, never text
    return dataclasses.replace(results, table=results.table.merge(geometry, on="cell_id", how="left"))


def cases_of(folder: Path) -> list[Case]:
    """One case per seed of every axis (and group of cells differing only in it) of ``folder``."""
    results = with_geometry(load_results(folder, committed_points(folder)))
    out = []
    for axis in results.axes:
        if axis.path == SUBJECT_AXIS:
            continue
        for _, sub in groups(results, axis):
            present = set(sub[axis.column].map(value_key))
            values = [v for v in axis.values if v in present]
            seeds = sorted(sub["seed"].unique())
            cells = {(row["seed"], value_key(row[axis.column])): row for row in sub.to_dict("records")}
            full = np.array([[_error(cells.get((s, v))) for v in values] for s in seeds])
            usable = [j for j in range(len(values)) if np.isfinite(full[:, j]).all()]
            eq = equivalence_set(full[:, usable]) if usable and len(seeds) >= 2 else None
            members = tuple(usable[j] for j in eq.members) if eq is not None else ()
            subject = subject_of(folder, sub)
            for i, s in enumerate(seeds):
                stats = {k: np.array([_number(cells.get((s, v)), k) for v in values]) for k in STATISTICS}
                out.append(Case(folder.name, subject, axis.path, stats, full[i], members))
    return out


def _fmt(x, digits=2):
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _rule_table(cases: list[Case], rules) -> tuple[list[str], dict]:
    lines = ["| rule | what it picks | trials it picked in | mean regret (pp) | normalised regret, 95 % interval | pick in the equivalence set |",
             "| --- | --- | --- | --- | --- | --- |"]
    data = {}
    for name in rules:
        what = RULES[name][0]
        s = evaluate(name, cases)
        data[name] = asdict(s) if s else None
        if s is None:
            lines.append(f"| {name} | {what} | 0 | - | - | - |")
            continue
        lines.append(f"| {name} | {what} | {s.cases} | {_fmt(s.regret, 3)} | {_fmt(s.normalised)} "
                     f"[{_fmt(s.low)}, {_fmt(s.high)}] | {s.in_equivalence} of {s.cases} |")
    return lines, data


def _held_out(cases: list[Case], rules) -> tuple[list[str], dict]:
    lines, data = [], {}
    for by in ("sweep", "subject"):
        o = leave_one_out(cases, by, rules)
        data[by] = {"difference": o.difference, "low": o.low, "high": o.high, "cases": o.cases,
                    "beats_paper": o.beats_paper, "folds": [
                        {"fold": f.fold, "chosen": f.chosen, "chosen_normalised": f.chosen_score.normalised if f.chosen_score else None,
                         "paper_normalised": f.paper_score.normalised if f.paper_score else None}
                        for f in o.folds]}
        lines += ["", f"Leave one {by} out: the rule with the lowest normalised regret on the others, applied to the "
                  "one held out, beside the paper's rule on the same trials.", "",
                  f"| {by} held out | rule chosen on the others | its normalised regret there | the paper's rule's |",
                  "| --- | --- | --- | --- |"]
        for f in o.folds:
            lines.append(f"| {markdown_cell(f.fold)} | {f.chosen} | {_fmt(f.chosen_score.normalised if f.chosen_score else None)} | "
                         f"{_fmt(f.paper_score.normalised if f.paper_score else None)} |")
        verdict = "beats the paper's rule beyond its interval" if o.beats_paper else "does not beat the paper's rule beyond its interval"
        lines += ["", f"Chosen rule minus the paper's, normalised regret over the {o.cases} held-out trials both picked in: "
                  f"{_fmt(o.difference)} [{_fmt(o.low)}, {_fmt(o.high)}]: choosing a rule this way {verdict}."]
    return lines, data


def markdown(cases: list[Case], command: str) -> tuple[str, dict]:
    """The Markdown and its numbers (JSON-able). Two analyses: every trial with the rules every table can feed (the paper's counts), and
    the trials whose tables hold the first images' geometry with every rule, so that rules are
    always compared on the same trials."""
    geo = [c for c in cases if has_geometry(c)]
    lines = ["# Early rules, out of sample", "",
             f"Early rules scored on results tables (`{command}`): {len(cases)} trials (a seed of an axis "
             f"of a sweep) from {len({c.sweep for c in cases})} sweeps and {len({c.subject for c in cases})} subjects. "
             "Regret: the pick's mean |%E| minus the trial's lowest (a pick that failed: the worst that did not); "
             "normalised: over a random pick's expected regret in that trial (0 the best, 1 chance). "
             "Equivalence set: the full grid's (one-sided paired t against the best over the seeds, Holm, 5 %).", "",
             f"## Every trial: the rules that read the paper's counts ({len(COUNT_RULES)})", ""]
    table, rules_all = _rule_table(cases, COUNT_RULES)
    held, held_all = _held_out(cases, COUNT_RULES)
    lines += table + held
    data: dict = {"rules": rules_all, "leave_one_out": held_all}
    folders = sorted({c.sweep for c in geo})
    lines += ["", f"## The trials with the first images' geometry: every rule ({len(RULES)})", "",
              f"{len(geo)} trials from {len(folders)} sweeps ({markdown_cell(', '.join(folders)) or 'none'}): the tables that recorded "
              "the geometry or whose cells' databases gave it (scripts/early_geometry.py).", ""]
    if geo:
        table, rules_geo = _rule_table(geo, RULES)
        lines += table
        data["geometry"] = {"sweeps": folders, "rules": rules_geo}
        if len(folders) >= 2:
            held, held_geo = _held_out(geo, RULES)
            lines += held
            data["geometry"]["leave_one_out"] = held_geo
    return "\n".join(lines) + "\n", data
