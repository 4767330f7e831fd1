"""The first images' geometry for a results folder made before the cell recorded it (issue 32).

Sweeps run with this code record ``first3_coverage_pct`` and the three-view mini-reconstruction
(``first3_mini_*``, ``first3_tri_angle_deg``) in their table. For a folder whose cells ran
before, this reads each cell's own COLMAP database (``cells/<id>/database.db``: the cell's
features and verified matches) and computes the same columns with the same function and the
cell's mapping options and seed (from the folder's resolved.json, read as data: the sweep is
not parsed again, so nothing it names is imported), into ``early_geometry.csv``
beside the table (one row per cell: ``cell_id``, ``seed`` and the columns). The table is left
as it was; `harness evaluate rules` joins the file where the table lacks the columns.

    .venv/bin/python scripts/early_geometry.py results/transfer-2048 [more folders]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pandas as pd  # noqa: E402

from harness.errors import ConfigError  # noqa: E402
from harness.machine import redirect_native_stderr  # noqa: E402
from harness.options import ReconstructionOptions  # noqa: E402
from harness.pipeline.early_geometry import COLUMNS, first_images_geometry  # noqa: E402
from harness.pipeline.reconstruct import mapping_options  # noqa: E402
from harness.sweep.checks import pycolmap_rejects  # noqa: E402
from harness.userfiles import read_bounded, regular_file  # noqa: E402

FILE = "early_geometry.csv"
#: A cell folder's name as harness writes it (Cell.cell_id): one path component, never "..".
CELL_ID = re.compile(r"[0-9]{4}[A-Za-z0-9.+-]{0,120}")


def _mapping(where: str, config) -> tuple[int, object]:
    """A cell's seed and its pycolmap mapping options from its resolved configuration, read as
    data: the folder's sweep is not parsed again (a sweep may name a subject module, and a
    results folder may come from someone else), so each value the options need is checked
    here and the mapper's own options against pycolmap."""
    import pycolmap

    rec = config.get("reconstruction") if isinstance(config, dict) else None
    seed = config.get("seed") if isinstance(config, dict) else None
    if not isinstance(rec, dict) or type(seed) is not int:
        raise ConfigError([f"{where}: no seed and reconstruction options"])
    threads, intrinsics = rec.get("num_threads", 1), rec.get("intrinsics", "estimate")
    refine, mapper = rec.get("refine_principal_point", False), rec.get("mapper", [])
    if type(threads) is not int or not 1 <= threads <= 256 or intrinsics not in ("estimate", "known") \
            or type(refine) is not bool or not isinstance(mapper, list):
        raise ConfigError([f"{where}.reconstruction: num_threads, intrinsics, refine_principal_point or mapper "
                           "is not what harness writes"])
    for pair in mapper:
        ok = (isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str) and pair[0].isidentifier()
              and not pair[0].startswith("_") and isinstance(pair[1], (bool, int, float, str)))
        if not ok or not hasattr(pycolmap.IncrementalPipelineOptions(), pair[0]) \
                or pycolmap_rejects("IncrementalPipelineOptions", pair[0], pair[1]) is not None:
            raise ConfigError([f"{where}.reconstruction.mapper: {pair!r} is not a pycolmap mapping option"])
    options = ReconstructionOptions(num_threads=threads, intrinsics=intrinsics, refine_principal_point=refine,
                                    mapper=tuple(tuple(p) for p in mapper))
    return seed, mapping_options(options, seed, fixed_camera=intrinsics == "known")


def folder_geometry(folder: Path) -> pd.DataFrame:
    """One row per cell of ``folder`` (as its resolved.json lists them) whose database exists."""
    resolved = folder / "resolved.json"
    try:
        doc = json.loads(read_bounded(resolved, 64 << 20, "a sweep's resolved configuration"))
    except (UnicodeDecodeError, ValueError):
        raise ConfigError([f"{resolved}: not JSON"]) from None
    cells = doc.get("cells") if isinstance(doc, dict) else None
    if not isinstance(cells, list):
        raise ConfigError([f"{resolved}: no list of cells"])
    rows = []
    for k, cell in enumerate(cells):
        where = f"{resolved}: cells[{k}]"
        cell_id = cell.get("cell_id") if isinstance(cell, dict) else None
        if not isinstance(cell_id, str) or not CELL_ID.fullmatch(cell_id):
            raise ConfigError([f"{where}.cell_id: {cell_id!r} is not a cell folder's name"])
        database = folder / "cells" / cell_id / "database.db"
        if not database.exists():
            continue  # not run (or cleaned)
        regular_file(database, "a COLMAP database")  # never a FIFO that would hang the reader
        seed, options = _mapping(where, cell.get("config"))
        try:
            with tempfile.TemporaryDirectory(prefix="harness-early-") as tmp, \
                    redirect_native_stderr(Path(tmp) / "colmap.log"):  # COLMAP's log, out of the way
                values = first_images_geometry(database, options)
        except RuntimeError as exc:  # pycolmap's word for a file that is not a COLMAP database
            raise ConfigError([f"{database}: not a COLMAP database ({' '.join(str(exc).split())[:160]})"]) from None
        rows.append({"cell_id": cell_id, "seed": seed, **values})
    return pd.DataFrame(rows, columns=["cell_id", "seed", *COLUMNS])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    args = ap.parse_args(argv)
    try:
        tables = [(folder, folder_geometry(folder)) for folder in args.folders]
    except ConfigError as exc:
        print("early_geometry: " + "; ".join(exc.problems), file=sys.stderr)
        return 2
    for folder, table in tables:
        table.to_csv(folder / FILE, index=False)
        print(f"{folder / FILE}: {len(table)} cells")
    return 0


if __name__ == "__main__":
    sys.exit(main())
