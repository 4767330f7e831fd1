"""Child-process entry point of a scheduled task (see :mod:`harness.schedule`)::

    python -m harness.worker RESULTS CACHE KIND INDEX [ANGLE ...]

It reads the sweep saved in RESULTS, does the one task, and writes its result (a cell's
``record.json``, or ``logs/<task>.json`` with the seconds of a render or capture task).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    from .config import load_sweep
    from .layout import Layout, atomic_write_text
    from .schedule import Task, run_task

    results, cache, kind, index, *angles = argv
    layout = Layout(Path(results), Path(cache))
    sweep = load_sweep(layout.sweep_file)
    task = Task(kind, int(index), tuple(float(a) for a in angles))
    result = run_task(task, sweep, layout, cache=os.environ.get("HARNESS_NO_STAGE_CACHE") != "1")
    if kind != "cell":
        atomic_write_text(layout.results / "logs" / f"{task.name}.json", json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
