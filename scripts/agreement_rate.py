"""How often the paper's early-inlier rule picks the lowest-error setting (issue 13, part 5),
seed by seed, over the analyses of several sweeps pooled.

    .venv/bin/python scripts/agreement_rate.py ANALYSIS [ANALYSIS ...] [--out agreement.md]

Each ANALYSIS is a ``summary.json`` that ``harness analyze`` wrote, or the folder holding it
(pick ``analysis-dense/`` for a sweep measured on the dense cloud). Every axis of every
analysis contributes one trial per seed: the compromise rule applied to that seed's own
first-three statistics, against that seed's own lowest mean |%E| (``per_seed`` in the
summary). Prints (and with ``--out`` writes) a Markdown table of the trials and the pooled rate
with its Wilson 95 % interval, beside the rate a pick at random would reach.

Seeds of one sweep share their renders, so their trials are not independent draws of a rig:
the interval is the binomial one of the trials as run, which is narrower than a rig-to-rig one.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.analysis.findings import SeedVerdict, pooled_agreement, summary_namer  # noqa: E402
from harness.analysis.load import value_label  # noqa: E402
from harness.analysis.report import code_text, markdown_cell  # noqa: E402


class Refused(Exception):
    """An input that is not what `harness analyze` writes: said, exit 2, nothing written."""


def _label(v, name=value_label) -> str:
    """A setting as a table cell, named by ``name`` (an axis's :func:`summary_namer`)."""
    return "–" if v is None else markdown_cell(name(v))


def _folder(path: Path) -> str:
    """The results folder an analysis belongs to (three sweeps are all called `transfer`)."""
    f = path if path.is_dir() else path.parent
    return f.parent.name if f.name.startswith("analysis") else f.name


def read(path: Path) -> dict:
    f = path / "summary.json" if path.is_dir() else path
    if not f.is_file():
        raise Refused(f"{f}: not found; run `harness analyze` on the results folder first")
    try:
        data = json.loads(f.read_text())  # plain JSON: nothing in it can execute
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise Refused(f"{f}: not JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("axes"), list):
        raise Refused(f"{f}: not a summary.json written by `harness analyze` (no list of axes)")
    return data


def verdicts_of(f: Path, axis: dict) -> list[SeedVerdict]:
    if "per_seed" not in axis:
        raise Refused(f"{f}: written before per-seed verdicts; run `harness analyze` again")
    try:
        return [SeedVerdict(**d) for d in axis["per_seed"]]
    except TypeError as exc:
        raise Refused(f"{f}: axis {axis.get('axis')!r}: a per_seed entry is not a verdict ({exc})") from None


def table(paths: list[Path]) -> str:
    lines = ["| results | sweep | axis | seed | rule picks | lowest error at | agree |", "|---|---|---|---|---|---|---|"]
    verdicts = []
    for path in paths:
        data = read(path)
        for axis in data["axes"]:
            found = verdicts_of(path, axis)
            group = axis.get("group") or {}
            # A code span: what is inside is never markup (code_text keeps it closed).
            name = code_text(str(axis.get("axis")) + (
                " (" + ", ".join(f"{k} = {value_label(v)}" for k, v in group.items()) + ")" if group else ""))
            name_of = summary_namer(axis)
            for v in found:
                verdicts.append(v)
                agree = {True: "yes", False: "no", None: "–"}[v.agrees]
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("analyses", nargs="+", type=Path, help="summary.json files or the folders holding them")
    ap.add_argument("--out", type=Path, help="also write the table here")
    args = ap.parse_args(argv)
    try:
        text = table(args.analyses)
    except Refused as exc:
        print(f"agreement_rate: {exc}", file=sys.stderr)
        return 2
    print(text, end="")
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
