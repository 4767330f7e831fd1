"""Run the golden sweep (tests/golden/sweep.yaml) and write its numbers to tests/golden/golden.json.

tests/test_golden.py runs the same sweep and compares: exactly where the code paths recorded
here (Mitsuba variant, Dr.Jit's LLVM target, OpenBLAS's kernels, library versions) are the
machine's own, within the tolerances written here where they are not. Remake it only when a
change is meant to change the numbers, and say why in the commit.

    .venv/bin/python scripts/make_golden.py
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

GOLDEN = ROOT / "tests" / "golden"
#: What decides the numbers beyond the sweep file: equal on a machine means equal numbers.
#: What decides the bits. The CPU's model is among them: an AMD EPYC and an Intel Xeon at the same
#: x86-64 level, Dr.Jit target and OpenBLAS kernels still give the golden sweep different features
#: (1815.3 against 1815.7 a view, measured 2026-12-20), so only the same model is held to the bit.
CODE_PATHS = ("cpu_model", "cpu_level", "mitsuba_variant", "drjit_llvm_target", "blas_coretype", "pycolmap_version",
              "mitsuba_version", "numpy_version", "opencv_version")
#: Columns compared, and the tolerance of each where the code paths differ (absolute for the
#: errors in percentage points, relative for counts; registered views exactly).
TOLERANCES = {"status": None, "registered": 0, "first3_features": 0.15, "first3_putative": 0.15,
              "first3_inliers": 0.15, "points3D": 0.15, "mean_abs_pct_error": 0.25, "pct_error_x1": 0.5,
              "pct_error_x2": 0.5, "pct_error_y1": 0.5, "pct_error_y2": 0.5, "pct_error_z1": 0.5,
              "pct_error_z2": 0.5, "mean_reproj_error_px": 0.15}
RELATIVE = {"first3_features", "first3_putative", "first3_inliers", "points3D", "mean_reproj_error_px"}


def run(out: Path, cache: Path):
    """The golden sweep's results table (run from cold into ``out`` with its own ``cache``)."""
    import harness

    return harness.run_sweep(GOLDEN / "sweep.yaml", out=out, cache=cache).table


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="harness-golden-") as tmp:
        table = run(Path(tmp) / "out", Path(tmp) / "cache")
    import math

    rows = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in table.sort_values("cell_id").to_dict("records")]
    doc = {"sweep": "tests/golden/sweep.yaml", "code_paths": {k: rows[0].get(k) for k in CODE_PATHS},
           "tolerances": TOLERANCES, "relative": sorted(RELATIVE),
           "cells": {r["cell_id"]: {k: r.get(k) for k in TOLERANCES} for r in rows}}
    (GOLDEN / "golden.json").write_text(json.dumps(doc, indent=1, sort_keys=True, default=str) + "\n")
    print(json.dumps(doc["code_paths"], indent=1))
    for cell, values in doc["cells"].items():
        print(cell, values["status"], values["mean_abs_pct_error"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
