"""The golden table: the tiny sweep of tests/golden/ gives golden.json's numbers, to the bit on a
machine whose code paths (Mitsuba variant, Dr.Jit's LLVM target, OpenBLAS kernels, library
versions) are the recorded ones, and within the recorded tolerances on any other."""

import json
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = json.loads((ROOT / "tests" / "golden" / "golden.json").read_text())


def differences(golden: dict, rows: dict, exact: bool) -> list[str]:
    """What in ``rows`` (cell id -> column -> value) disagrees with ``golden``: any difference when
    ``exact``, else one beyond the column's tolerance (relative for counts, absolute otherwise)."""
    out = []
    if set(rows) != set(golden["cells"]):
        return [f"cells {sorted(rows)} are not the golden {sorted(golden['cells'])}"]
    for cell, want in golden["cells"].items():
        for col, expected in want.items():
            got = rows[cell].get(col)
            if isinstance(got, float) and math.isnan(got):
                got = None
            if got == expected:
                continue
            tol = golden["tolerances"][col]
            if exact or tol is None or got is None or expected is None:
                out.append(f"{cell} {col}: {got!r}, golden {expected!r}")
                continue
            scale = abs(expected) if col in golden["relative"] else 1.0
            if abs(got - expected) > tol * scale:
                out.append(f"{cell} {col}: {got!r}, golden {expected!r} (tolerance {tol}"
                           f"{' relative' if col in golden['relative'] else ''})")
    return out


def test_differences_apply_the_tolerances():
    golden = {"cells": {"c": {"status": "ok", "points3D": 1000, "mean_abs_pct_error": 0.3}},
              "tolerances": {"status": None, "points3D": 0.1, "mean_abs_pct_error": 0.25}, "relative": ["points3D"]}
    same = {"c": {"status": "ok", "points3D": 1000, "mean_abs_pct_error": 0.3}}
    near = {"c": {"status": "ok", "points3D": 1090, "mean_abs_pct_error": 0.5}}
    assert differences(golden, same, exact=True) == []
    assert len(differences(golden, near, exact=True)) == 2
    assert differences(golden, near, exact=False) == []
    far = {"c": {"status": "ok", "points3D": 1200, "mean_abs_pct_error": 0.6}}
    assert len(differences(golden, far, exact=False)) == 2
    assert differences(golden, {"c": {"status": "failed", "points3D": 1000, "mean_abs_pct_error": 0.3}},
                       exact=False) == ["c status: 'failed', golden 'ok'"]
    assert differences(golden, {"d": {}}, exact=False)[0].startswith("cells")
    nan = {"c": {"status": "ok", "points3D": 1000, "mean_abs_pct_error": float("nan")}}
    assert differences(golden, nan, exact=False) == ["c mean_abs_pct_error: None, golden 0.3"]


@pytest.mark.slow
def test_the_golden_sweep_reproduces_the_golden_table(tmp_path):
    sys.path.insert(0, str(ROOT / "scripts"))
    from make_golden import CODE_PATHS, run

    table = run(tmp_path / "out", tmp_path / "cache")
    rows = {r["cell_id"]: r for r in table.to_dict("records")}
    here = {k: table[k].iloc[0] for k in CODE_PATHS}
    exact = here == GOLDEN["code_paths"]
    problems = differences(GOLDEN, rows, exact)
    assert not problems, (f"{'same' if exact else 'other'} code paths ({here}):\n" + "\n".join(problems))


def test_the_lock_pins_the_golden_tables_libraries_and_every_dependency():
    """constraints.txt (what scripts/setup and CI install) holds the library versions the golden
    table was made with, and a version of every dependency pyproject.toml declares."""
    import re
    import tomllib

    lock = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            lock[re.sub(r"[-_.]+", "-", name).lower()] = version
    golden = json.loads((ROOT / "tests" / "golden" / "golden.json").read_text())
    recorded = golden["code_paths"]
    for package, column in (("pycolmap", "pycolmap_version"), ("mitsuba", "mitsuba_version"),
                            ("numpy", "numpy_version"), ("opencv-contrib-python-headless", "opencv_version")):
        assert lock[package].startswith(recorded[column]), (package, lock[package], recorded[column])
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = project["dependencies"] + project["optional-dependencies"]["test"]
    for requirement in declared:
        name = re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.-]+", requirement).group(0)).lower()
        assert name in lock, f"{name} is declared but not in constraints.txt"
