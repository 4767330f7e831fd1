"""scripts/early_geometry.py on a results folder someone else may have made: the cells' own
databases are read as data (resolved.json for the options; nothing imported), the same figures
as the cell's come out, and a malformed folder is refused with its file, exit 2, nothing written."""

import importlib.util
import json
import os
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
CELL = "0000-clip1-s3-abcdef12"


def _script():
    spec = importlib.util.spec_from_file_location("early_geometry_script", ROOT / "scripts" / "early_geometry.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _folder(tmp_path, config=None, cell_id=CELL):
    import pycolmap

    folder = tmp_path / "results"
    (folder / "cells" / CELL).mkdir(parents=True)
    o = pycolmap.SyntheticDatasetOptions()
    o.num_rigs, o.num_cameras_per_rig, o.num_frames_per_rig, o.num_points3D = 1, 1, 3, 100
    o.num_points2D_without_point3D = 0
    pycolmap.set_random_seed(2)
    db = pycolmap.Database.open(str(folder / "cells" / CELL / "database.db"))
    pycolmap.synthesize_dataset(o, db)
    db.close()
    config = {"seed": 3, "reconstruction": {"num_threads": 1, "mapper": []}} if config is None else config
    (folder / "resolved.json").write_text(json.dumps({"cells": [{"cell_id": cell_id, "config": config}]}))
    return folder


def test_a_folders_cells_get_the_cells_own_figures(tmp_path):
    from harness.options import ReconstructionOptions
    from harness.pipeline.early_geometry import first_images_geometry
    from harness.pipeline.reconstruct import mapping_options

    folder = _folder(tmp_path)
    assert _script().main([str(folder)]) == 0
    (row,) = pd.read_csv(folder / "early_geometry.csv").to_dict("records")
    expected = first_images_geometry(folder / "cells" / CELL / "database.db", mapping_options(ReconstructionOptions(), 3))
    assert row["cell_id"] == CELL and row["seed"] == 3
    assert row["first3_mini_registered"] == 3
    assert row["first3_tri_angle_deg"] == pytest.approx(expected["first3_tri_angle_deg"])
    assert sorted(p.name for p in folder.iterdir()) == ["cells", "early_geometry.csv", "resolved.json"]


@pytest.mark.parametrize("config, cell_id, said", [
    ({"seed": 3, "reconstruction": {"mapper": [["__class__", 1]]}}, CELL, "reconstruction.mapper"),
    ({"seed": 3, "reconstruction": {"mapper": [["no_such_option", 1]]}}, CELL, "reconstruction.mapper"),
    ({"seed": "3", "reconstruction": {}}, CELL, "no seed and reconstruction options"),
    ({"seed": 3, "reconstruction": {"num_threads": 0}}, CELL, "num_threads"),
    ({"seed": 3, "reconstruction": {}}, "../../elsewhere", "is not a cell folder's name"),
])
def test_a_malformed_resolved_configuration_is_refused(tmp_path, capsys, config, cell_id, said):
    folder = _folder(tmp_path, config, cell_id)
    assert _script().main([str(folder)]) == 2
    err = capsys.readouterr().err
    assert "resolved.json" in err and said in err and "Traceback" not in err
    assert not (folder / "early_geometry.csv").exists()


def test_a_database_that_is_not_one_is_refused(tmp_path, capsys):
    folder = _folder(tmp_path)
    database = folder / "cells" / CELL / "database.db"
    database.write_bytes(b"not sqlite at all " * 100)
    assert _script().main([str(folder)]) == 2
    assert "database.db: not a COLMAP database" in capsys.readouterr().err
    database.unlink()
    os.mkfifo(database)  # a FIFO would block the reader: refused before it is opened
    assert _script().main([str(folder)]) == 2
    assert "FIFO" in capsys.readouterr().err
    assert not (folder / "early_geometry.csv").exists()
