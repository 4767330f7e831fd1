"""A race (:mod:`harness.analysis.race`) or a TPE search (:mod:`harness.analysis.tpe`) replayed
on full-grid results tables (``harness evaluate race|tpe RESULTS...``, issue 32).

For each results folder, each swept axis and each group of cells differing only in it: the
trials x settings table of mean |%E| (the seeds in order; NaN where a cell failed), the search
run on it with each cell's number read from the table when the search asks for it, and the
full grid's answer. The race: the cells it measured against the grid's, its pick, whether the
pick lies in the grid's equivalence set and whether its survivors are that set. TPE: on each
axis it measures half the settings (rounded up), each on every trial, its objective a setting's
mean over the trials; over 10 sampler seeds, how often its pick (the lowest mean measured) lies
in the grid's equivalence set and what it costs over the grid's best, beside as many settings
drawn at random. Every folder is read as data (:func:`harness.analysis.load.load_results`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from harness.analysis.findings import ERROR, SUBJECT_AXIS
from harness.analysis.load import committed_points, groups, load_results, value_key
from harness.analysis.report import code_text, markdown_cell
from harness.errors import Status

#: Sampler seeds (and random draws) a TPE replay averages over.
TPE_SEEDS = range(10)


def full_matrix(sub, axis) -> tuple[list, np.ndarray]:
    """Settings (axis order) and the trials x settings mean |%E| of ``sub``, NaN where a cell
    failed or was not run."""
    seeds = sorted(sub["seed"].unique())
    ok = sub[sub["status"] == Status.OK]
    errors = {(s, value_key(v)): float(e) for s, v, e in zip(ok["seed"], ok[axis.column], ok[ERROR])}
    present = set(sub[axis.column].map(value_key))
    values = [v for v in axis.values if v in present]
    m = np.array([[errors.get((s, v), math.nan) for v in values] for s in seeds])
    return values, m


def axis_tables(folder: Path):
    """``(points, axis, group, settings, trials x settings errors)`` for every swept axis (and
    group of cells differing only in it) of a results folder, the subject axis aside; measured
    on the points its cells were (:func:`committed_points`)."""
    points = committed_points(folder)
    results = load_results(folder, points)
    for axis in results.axes:
        if axis.path == SUBJECT_AXIS:
            continue
        for group, sub in groups(results, axis):
            yield (points, axis, group, *full_matrix(sub, axis))


def _group(group: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in group.items()) or "-"


def race_rows(folder: Path, first: int = 2) -> list[dict]:
    """One row per axis (and group) of ``folder`` with at least 2 trials and 2 settings: the
    race replayed on it (all settings on the ``first`` trials, then drop what is shown worse)."""
    from harness.analysis.race import replay

    out = []
    for points, axis, group, values, m in axis_tables(folder):
        if m.shape[0] < 2 or m.shape[1] < 2:
            continue
        r = replay(m, first=first)
        label = axis.label
        out.append({
            "folder": Path(folder).name, "points": points, "axis": axis.path, "group": _group(group),
            "settings": len(values), "trials": int(m.shape[0]),
            "cells": r.cells, "grid_cells": r.total, "fraction": round(r.fraction, 3),
            "pick": None if r.pick is None else label(values[r.pick]),
            "survivors": [label(values[j]) for j in r.survivors],
            "grid_best": None if r.grid_best is None else label(values[r.grid_best]),
            "grid_equivalent": [label(values[j]) for j in r.grid_equivalent],
            "pick_in_grid_set": r.pick_in_grid_set,
            "survivors_are_grid_set": set(r.survivors) == set(r.grid_equivalent),
            "stop": r.stop_reason,
        })
    return out


def tpe_replay(values: list, m: np.ndarray) -> dict | None:
    """TPE and random picks of half the settings over one trials x settings table (module doc);
    None where the grid has no equivalence set."""
    from harness.analysis.resolve import equivalence_set
    from harness.analysis.tpe import Dimension, Space, random_search, tpe_search

    n = len(values)
    usable = [j for j in range(n) if np.isfinite(m[:, j]).all()]
    eq = equivalence_set(m[:, usable]) if usable else None
    if eq is None:
        return None
    grid_set = {usable[j] for j in eq.members}
    means = np.array([m[:, j].mean() if j in usable else math.nan for j in range(n)])
    best, worst = float(np.nanmin(means)), float(np.nanmax(means))
    ordered = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values) and len(set(values)) == n
    space = Space((Dimension("axis", n, ordered),), {(j,): j for j in range(n)})
    budget = math.ceil(n / 2)
    tpe_picks, random_picks = [], []
    for seed in TPE_SEEDS:
        tpe_picks.append(tpe_search(space, lambda j: float(means[j]), budget, seed=seed).best)
        drawn = [j for j in random_search(n, budget, np.random.default_rng(seed)) if math.isfinite(means[j])]
        random_picks.append(min(drawn, key=lambda j: (means[j], j)) if drawn else None)

    def regret(picks):
        return round(float(np.mean([(means[p] if p is not None else worst) - best for p in picks])), 3)

    return {"settings": n, "trials": int(m.shape[0]), "measured": budget, "cells": budget * int(m.shape[0]),
            "grid_cells": int(m.size), "as": "ordered" if ordered else "category", "grid_set": sorted(grid_set),
            "tpe_in_set": sum(p in grid_set for p in tpe_picks), "random_in_set": sum(p in grid_set for p in random_picks),
            "tpe_regret": regret(tpe_picks), "random_regret": regret(random_picks), "runs": len(TPE_SEEDS),
            "tpe_no_pick": sum(p is None for p in tpe_picks), "random_no_pick": sum(p is None for p in random_picks)}


def tpe_rows(folder: Path) -> list[dict]:
    """One row per axis (and group) of ``folder`` with at least 2 trials and 3 settings."""
    out = []
    for points, axis, group, values, m in axis_tables(folder):
        row = tpe_replay(values, m) if m.shape[0] >= 2 and len(values) >= 3 else None
        if row is None:
            continue
        row["grid_set"] = [axis.label(values[j]) for j in row["grid_set"]]
        out.append({"folder": Path(folder).name, "points": points, "axis": axis.path, "group": _group(group), **row})
    return out


def _none(n: int) -> str:
    return f" ({n} no pick)" if n else ""


def _where(r: dict) -> str:
    """A row's folder, points, axis and group as Markdown table cells (inert: a folder may be
    someone else's)."""
    return f"| {markdown_cell(r['folder'])} ({r['points']}) | {code_text(r['axis'])} | {markdown_cell(r['group'])} |"


def tpe_markdown(rows: list[dict], command: str) -> str:
    runs = rows[0]["runs"] if rows else 0
    lines = [f"TPE search replayed on full grids (`{command}`): on each axis TPE measures half the "
             "settings (rounded up), each on every trial, its objective the setting's mean |%E| over the trials "
             "read from the table (a setting that failed on a trial: the worst met so far); its pick is the lowest "
             f"mean it measured. Over {runs} sampler seeds, beside as many settings drawn at random (the same "
             "budget): how often the pick lies in the full grid's equivalence set, and its mean regret (the pick's "
             "mean |%E| over the grid's best, percentage points; where every setting it measured failed it has no "
             "pick, counted in brackets, and costs as much as the worst setting that did not fail).", "",
             "| folder | axis | group | settings x trials | cells measured / grid | axis as | grid's equivalence set | "
             f"TPE pick in it (of {runs}) | random pick in it | TPE regret | random regret |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"{_where(r)} {r['settings']} x {r['trials']} | {r['cells']} / {r['grid_cells']} | {r['as']} | "
                     f"{markdown_cell(', '.join(str(v) for v in r['grid_set']))} | {r['tpe_in_set']}"
                     f"{_none(r['tpe_no_pick'])} | {r['random_in_set']}{_none(r['random_no_pick'])} | "
                     f"{r['tpe_regret']:.3f} | {r['random_regret']:.3f} |")
    cells, grid = sum(r["cells"] for r in rows), sum(r["grid_cells"] for r in rows)
    t, rnd = sum(r["tpe_in_set"] for r in rows), sum(r["random_in_set"] for r in rows)
    total = runs * len(rows)
    if rows:
        lines += ["", f"Overall: {cells} of {grid} cells ({100 * cells / max(grid, 1):.0f} %); the pick lies in the "
                  f"grid's equivalence set in {t} of {total} TPE searches against {rnd} of {total} random draws; mean "
                  f"regret {np.mean([r['tpe_regret'] for r in rows]):.3f} pp (TPE) against "
                  f"{np.mean([r['random_regret'] for r in rows]):.3f} (random) over the {len(rows)} axes."]
    else:
        lines += ["", "No axis had 2 trials and 3 settings with an equivalence set to replay on."]
    return "\n".join(lines) + "\n"


def race_markdown(rows: list[dict], first: int, command: str) -> str:
    lines = [f"Race replayed on full grids (`{command}`): all settings on the first {first} trials, "
             "then after each trial the settings shown worse than the best (one-sided paired t, Holm, 5 %) or "
             "failed are dropped; each cell's mean |%E| is read from the table when the race asks for it.", "",
             "| folder | axis | group | settings x trials | race cells / grid cells | race's pick | in the grid's "
             "equivalence set | race survivors = grid set | stopped |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"{_where(r)} {r['settings']} x {r['trials']} | "
                     f"{r['cells']} / {r['grid_cells']} ({100 * r['fraction']:.0f} %) | {markdown_cell(r['pick'])} | "
                     f"{'yes' if r['pick_in_grid_set'] else 'no'} | {'yes' if r['survivors_are_grid_set'] else 'no'} | "
                     f"{r['stop']} |")
    cells = sum(r["cells"] for r in rows)
    grid = sum(r["grid_cells"] for r in rows)
    hits = sum(r["pick_in_grid_set"] for r in rows)
    same = sum(r["survivors_are_grid_set"] for r in rows)
    lines += ["", f"Overall: {cells} of {grid} cells ({100 * cells / max(grid, 1):.0f} %); the pick lies in the full "
              f"grid's equivalence set in {hits} of {len(rows)} races; the survivors are that set in {same} of "
              f"{len(rows)}."]
    return "\n".join(lines) + "\n"
