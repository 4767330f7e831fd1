"""The first images' geometry for a results folder made before the cell recorded it (issue 32).

Sweeps run with this code record ``first3_coverage_pct`` and the three-view mini-reconstruction
(``first3_mini_*``, ``first3_tri_angle_deg``) in their table. For a folder whose cells ran
before, this reads each cell's own COLMAP database (``cells/<id>/database.db``: the cell's
features and verified matches) and computes the same columns with the same function and the
cell's mapping options and seed (from the folder's sweep.yaml), into ``early_geometry.csv``
beside the table (one row per cell: ``cell_id``, ``seed`` and the columns). The table is left
as it was; scripts/evaluate_predictors.py joins the file where the table lacks the columns.

    .venv/bin/python scripts/early_geometry.py results/transfer-2048 [more folders]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pandas as pd  # noqa: E402

from harness.machine import redirect_native_stderr  # noqa: E402
from harness.pipeline.early_geometry import COLUMNS, first_images_geometry  # noqa: E402
from harness.pipeline.reconstruct import mapping_options  # noqa: E402
from harness.sweep.parser import load_sweep  # noqa: E402

FILE = "early_geometry.csv"


def folder_geometry(folder: Path) -> pd.DataFrame:
    """One row per cell of ``folder`` whose database exists."""
    sweep = load_sweep(folder / "sweep.yaml")
    rows = []
    for cell in sweep.cells:
        database = folder / "cells" / cell.cell_id / "database.db"
        if not database.exists():
            continue
        rec = cell.config.reconstruction
        options = mapping_options(rec, cell.config.seed, fixed_camera=rec.intrinsics == "known")
        with redirect_native_stderr(folder / "early_geometry.log"):  # COLMAP's log, out of the way
            values = first_images_geometry(database, options)
        rows.append({"cell_id": cell.cell_id, "seed": cell.config.seed, **values})
    return pd.DataFrame(rows, columns=["cell_id", "seed", *COLUMNS])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    args = ap.parse_args(argv)
    for folder in args.folders:
        table = folder_geometry(folder)
        table.to_csv(folder / FILE, index=False)
        print(f"{folder / FILE}: {len(table)} cells")
    return 0


if __name__ == "__main__":
    sys.exit(main())
