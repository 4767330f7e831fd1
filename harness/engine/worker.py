"""Child-process entry point of a scheduled task (see :mod:`harness.engine.schedule`)::

    python -m harness.engine.worker RESULTS CACHE KIND INDEX [ANGLE ...]

It reads the sweep saved in RESULTS, does the one task, and writes its result (a cell's
``record.json``, or ``logs/<task>.json`` with the seconds of a render or capture task).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from harness.errors import FAULT_EXIT, FAULT_PREFIX
from harness.machine import pin_blas

# A child task pins OpenBLAS's kernels before anything it runs imports numpy.
pin_blas()


def main(argv: list[str]) -> int:
    from harness.engine.schedule import Task, run_task
    from harness.errors import is_environment_error
    from harness.store.layout import Layout
    from harness.sweep.parser import load_sweep

    results, cache, kind, index, *angles = argv
    layout = Layout(Path(results), Path(cache))
    try:
        sweep = load_sweep(layout.sweep_file)
        task = Task(kind, int(index), tuple(float(a) for a in angles))
        run_task(task, sweep, layout, cache=os.environ.get("HARNESS_NO_STAGE_CACHE") != "1")  # logs itself
    except Exception as exc:
        if not is_environment_error(exc, layout.results, layout.cache):
            raise
        # The parent reads this line back: a fault of the machine is not the cell's outcome.
        print(f"{FAULT_PREFIX}{exc}", file=sys.stderr, flush=True)
        return FAULT_EXIT
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
