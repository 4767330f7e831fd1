"""The calibration table of a rig (issue 13): what a sweep of unfiltered cells (one per subject
and seed, e.g. ``sweeps/calibration.yaml``) measured, next to what the paper reports.

    .venv/bin/python scripts/calibration_table.py RESULTS_FOLDER [RESULTS_FOLDER ...] [--out docs/results/calibration-2048/calibration.md]

Several folders are one table (a sweep run in parts, e.g. one subject at a time).

Prints (and with ``--out`` writes) a Markdown table: per subject, the mean and standard
deviation over the seeds of the first three images' features, percent matched and percent
inliers, the sparse and dense mean |%E|, and the registered views.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd
import yaml

#: What the paper's text states for its unfiltered sets (seed 001); its figures carry the
#: rest, which its text does not give as numbers.
PAPER = {
    "dragonfly": {"error": "1.85 % (Table I, unfiltered)"},
    "cuboid": {"error": "of order 1-2 % (plotted in Figs 3-4; the text gives no number)"},
}
#: The paper's counts are plotted (Figs 5-6, 8-9, 12-13), not given as numbers.
PLOTTED = "plotted only (Figs 5-6, 8-9, 12-13)"
ROWS = (("first3_features", "features per image (first 3)", "{:.0f}"),
        ("first3_pct_matched", "% matched (first 3)", "{:.1f}"),
        ("first3_pct_inliers", "% inliers (first 3)", "{:.1f}"),
        ("mean_abs_pct_error", "mean \\|%E\\|, sparse points", "{:.2f}"),
        ("dense_mean_abs_pct_error", "mean \\|%E\\|, dense cloud", "{:.2f}"),
        ("registered", "views registered", "{:.0f}"))


def subject_of(label: str) -> str:
    return "dragonfly" if "dragonfly" in str(label) else "cuboid" if "cuboid" in str(label) else str(label)


def cell(values: pd.Series, fmt: str) -> str:
    v = pd.to_numeric(values, errors="coerce").dropna()
    if v.empty:
        return "unmeasurable"
    text = fmt.format(v.mean())
    if len(v) > 1:
        text += " +- " + fmt.format(v.std(ddof=1))
    return text + (f" ({len(v)} of {len(values)})" if len(v) < len(values) else "")


def table(results: pd.DataFrame) -> str:
    key = "scene" if "scene" in results.columns else None
    groups = results.groupby(results[key].map(subject_of)) if key else [("subject", results)]
    lines = []
    for subject, rows in groups:
        seeds = ", ".join(str(s) for s in sorted(rows["seed"]))
        lines += [f"**{subject}** (seeds {seeds}; rig {rows['rig'].iloc[0] if 'rig' in rows else 'clean'})", "",
                  "| metric | harness | paper |", "| --- | --- | --- |"]
        for column, name, fmt in ROWS:
            if column in rows.columns:
                paper = PAPER.get(subject, {}).get("error", "") if "%E" in name else PLOTTED
                paper = "" if column == "registered" else paper
                lines.append(f"| {name} | {cell(rows[column], fmt)} | {paper} |")
        lines.append("")
    return "\n".join(lines)


def scene_of(sweep_file: Path) -> str:
    """The one scene a sweep ran, from its saved sweep file (a table has no scene column where
    the scene was not swept)."""
    if not sweep_file.is_file():
        return "subject"
    scene = (yaml.safe_load(sweep_file.read_text()) or {}).get("scene")
    if isinstance(scene, list) and len(scene) == 1:
        scene = scene[0]
    if isinstance(scene, dict):
        return str(scene.get("label") or scene.get("type") or "subject")
    return str(scene)


def read(folder: Path) -> pd.DataFrame:
    results = pd.read_csv(folder / "results.csv")
    if "scene" not in results.columns:
        results["scene"] = scene_of(folder / "sweep.yaml")
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, nargs="+")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    # failed cells count as unmeasured
    try:
        results = pd.concat([read(folder) for folder in args.results], ignore_index=True)
    except (OSError, yaml.YAMLError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        print(f"calibration_table: not a results folder ({' '.join(str(exc).split())[:200]})", file=sys.stderr)
        return 2
    text = table(results)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
