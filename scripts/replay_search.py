"""Replay a race (harness.analysis.race) on committed full-grid tables (issue 32).

For each results folder, each swept axis and each group of cells differing only in it: the
trials x settings table of mean |%E| (the seeds in order; NaN where a cell failed), a race run
on it with each cell's number read from the table when the race asks for it, and the full
grid's answer. Writes a Markdown table (and the same rows as JSON beside it) with the cells the
race measured against the grid's, its pick, whether the pick lies in the grid's equivalence set
and whether its survivors are that set:

    .venv/bin/python scripts/replay_search.py docs/results/angle-2048 ... [--out docs/results/search-replay/replay.md]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from harness.analysis.findings import ERROR, SUBJECT_AXIS  # noqa: E402
from harness.analysis.load import committed_points, groups, load_results, value_key  # noqa: E402
from harness.analysis.race import replay  # noqa: E402
from harness.errors import Status  # noqa: E402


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


def rows_of(folder: Path, first: int) -> list[dict]:
    points = committed_points(folder)
    results = load_results(folder, points)
    out = []
    for axis in results.axes:
        if axis.path == SUBJECT_AXIS:
            continue
        for group, sub in groups(results, axis):
            values, m = full_matrix(sub, axis)
            if m.shape[0] < 2 or m.shape[1] < 2:
                continue
            r = replay(m, first=first)
            label = axis.label
            out.append({
                "folder": folder.name, "points": points, "axis": axis.path,
                "group": ", ".join(f"{k}={v}" for k, v in group.items()) or "-",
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


def _cell(text) -> str:
    """Text for a Markdown table cell (a zip group's "1 | 0.7" would split the row)."""
    return str(text).replace("|", "\\|")


def markdown(rows: list[dict], first: int, command: str) -> str:
    lines = [f"Race replayed on committed full grids (`{command}`): all settings on the first {first} trials, "
             "then after each trial the settings shown worse than the best (one-sided paired t, Holm, 5 %) or "
             "failed are dropped; each cell's mean |%E| is read from the table when the race asks for it.", "",
             "| folder | axis | group | settings x trials | race cells / grid cells | race's pick | in the grid's "
             "equivalence set | race survivors = grid set | stopped |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['folder']} ({r['points']}) | {_cell(r['axis'])} | {_cell(r['group'])} | "
                     f"{r['settings']} x {r['trials']} | "
                     f"{r['cells']} / {r['grid_cells']} ({100 * r['fraction']:.0f} %) | {_cell(r['pick'])} | "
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--first", type=int, default=2, help="trials every setting runs before the first test")
    ap.add_argument("--out", type=Path, help="write the Markdown here (and the rows as JSON beside it)")
    args = ap.parse_args(argv)
    rows = [row for folder in args.folders for row in rows_of(folder, args.first)]
    command = "scripts/replay_search.py " + " ".join(str(f) for f in args.folders)
    text = markdown(rows, args.first, command)
    print(text, end="")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
        args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
