"""``harness evaluate KIND PATHS...``: what several sweeps say together, read from their results
folders (or analyses) as data: ``rules``, the early rules scored out of sample
(:mod:`harness.analysis.out_of_sample`); ``race`` and ``tpe``, a search replayed on full grids
(:mod:`harness.analysis.replay`); ``agreement``, the paper's rule seed by seed, pooled
(:mod:`harness.analysis.agreement`). Prints Markdown; ``--out FILE`` writes it too, and for
``rules``, ``race`` and ``tpe`` its numbers as JSON beside it (``FILE`` with ``.json``)."""

from __future__ import annotations

import json
from pathlib import Path

from harness.errors import ConfigError

KINDS = ("rules", "race", "tpe", "agreement")


def evaluate(kind: str, paths: list[Path], first: int = 2) -> tuple[str, object]:
    """The Markdown and the numbers (None for ``agreement``) of ``kind`` over ``paths``."""
    paths = [Path(p) for p in paths]
    command = f"harness evaluate {kind} " + " ".join(str(p) for p in paths)
    if kind == "agreement":
        from harness.analysis.agreement import table

        return table(paths), None
    for p in paths:
        if not p.is_dir():
            raise ConfigError([f"{p}: no such results folder"])
    if kind == "rules":
        from harness.analysis.out_of_sample import cases_of, markdown

        return markdown([c for p in paths for c in cases_of(p)], command)
    from harness.analysis import replay

    if kind == "tpe":
        rows = [row for p in paths for row in replay.tpe_rows(p)]
        return replay.tpe_markdown(rows, command), rows
    if first < 2:
        raise ConfigError([f"--first {first}: a race runs every setting on at least 2 trials before its first test"])
    rows = [row for p in paths for row in replay.race_rows(p, first)]
    return replay.race_markdown(rows, first, command), rows


def cmd_evaluate(args) -> int:
    text, data = evaluate(args.kind, args.paths, args.first)
    if not args.quiet:
        print(text, end="")
    if args.out:
        from harness.store.layout import atomic_write_text, json_safe

        args.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out, text)
        if data is not None:
            atomic_write_text(args.out.with_suffix(".json"), json.dumps(json_safe(data), indent=1) + "\n")
        if args.quiet:
            print(args.out)
    return 0
