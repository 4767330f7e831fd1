"""Rewrite the committed reports and figures under docs/results with this checkout's analysis.

Each committed results folder keeps `harness analyze`'s output beside its table (report.md,
summary.json, figures/ as PNG) rather than in an analysis/ subfolder. This script analyses each
folder into a scratch folder and copies those files into place, replacing the figures the
analysis made before (never the table, the sweep or any other file). A folder whose report
ranked by the dense cloud is analysed with --points dense again; dense-1024 keeps both (its
dense/ subfolder).

    .venv/bin/python scripts/regenerate_reports.py            # every folder
    .venv/bin/python scripts/regenerate_reports.py docs/results/dino
"""

from __future__ import annotations

import re
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
#: The figures harness's analysis writes (this version's and earlier ones'): only these are replaced.
MADE = re.compile(r"(paper|early|errors|matching|features|heatmap)_.*\.(png|pdf)")


def committed_points(folder: Path) -> str:
    from harness.analysis.load import committed_points as points

    return points(folder)


def regenerate(folder: Path, points: str, into: Path) -> list[str]:
    from harness.analysis.report import analyze

    with tempfile.TemporaryDirectory() as scratch:
        a = analyze(folder, Path(scratch) / "analysis", points)
        figures = into / "figures"
        figures.mkdir(parents=True, exist_ok=True)
        for old in figures.iterdir():
            if MADE.fullmatch(old.name):
                old.unlink()
        made = []
        for f in sorted(Path(a.report.parent / "figures").glob("*.png")):
            shutil.copy2(f, figures / f.name)
            made.append(f.name)
        shutil.copy2(a.report, into / "report.md")
        shutil.copy2(a.summary, into / "summary.json")
    return made


def main(argv: list[str]) -> int:
    folders = [Path(a) for a in argv] or sorted(p.parent for p in RESULTS.rglob("results.csv"))
    for folder in folders:
        if not (folder / "report.md").is_file():
            print(f"{folder}: no report committed; left alone")
            continue
        made = regenerate(folder, committed_points(folder), folder)
        print(f"{folder}: {committed_points(folder)} points, {len(made)} figures")
        if folder.name == "dense-1024" and (folder / "dense" / "report.md").is_file():
            made = regenerate(folder, "dense", folder / "dense")
            print(f"{folder / 'dense'}: dense points, {len(made)} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
