"""Folders someone else wrote (a results folder, a render folder) never choose what harness
imports: a saved sweep or a ground truth that names a module is read without importing it."""

import json
import shutil
import sys

import numpy as np
import pandas as pd
import pytest

from harness.analysis.load import load_results, read_grid
from harness.cli import main
from harness.store.integrity import write_manifest
from harness.subjects import SubjectError, builtin_only, get_subject, recorded_subject
from harness.subjects.cuboid import Cuboid
from harness.sweep.grid import Axis, Grid
from harness.sweep.parser import parse_sweep
from tests.conftest import snapshot

PLANTED = '''
import pathlib
pathlib.Path({sentinel!r}).write_text("imported")
from harness.subjects.cuboid import Cuboid as Thing
'''


@pytest.fixture
def planted(tmp_path, monkeypatch):
    """A module on the path (as a lab sets PYTHONPATH for its subjects) that leaves a file when
    it is imported: the proof that something imported it."""
    lib = tmp_path / "lib"
    lib.mkdir()
    sentinel = tmp_path / "IMPORTED"
    (lib / "planted_mod.py").write_text(PLANTED.format(sentinel=str(sentinel)))
    monkeypatch.syspath_prepend(str(lib))
    yield sentinel
    sys.modules.pop("planted_mod", None)
    get_subject.cache_clear()


def _results(folder, scene_type):
    folder.mkdir()
    (folder / "sweep.yaml").write_text(
        f"name: planted\nscene: {{type: {scene_type!r}}}\npreprocess:\n  - {{op: clahe, clip_limit: [1.0, 2.0]}}\n")
    rows = [{"cell_id": f"000{i}-x", "seed": 0, "status": "ok", "failure_stage": "", "failure_reason": "",
             "preprocess_0_clip_limit": clip, "mean_abs_pct_error": 0.1 * (i + 1), "first3_pct_inliers": 90.0 + i,
             "first3_pct_matched": 30.0, "first3_features": 1000 + i, "first3_putative": 100, "first3_inliers": 90,
             "registered": 12} for i, clip in enumerate((1.0, 2.0))]
    pd.DataFrame(rows).to_csv(folder / "results.csv", index=False)
    return folder


@pytest.mark.parametrize("scene_type", ["planted_mod", "planted_mod:Thing", "this:X"])
def test_a_saved_sweep_naming_a_module_is_refused_without_importing_it(tmp_path, planted, scene_type, capsys):
    folder = _results(tmp_path / "res", scene_type)
    before = snapshot(folder)
    for command in (["analyze", str(folder)], ["plot", str(folder)]):
        assert main(command) == 2
        err = capsys.readouterr()
        refused, hint = err.err.strip().splitlines()  # the refusal, then what the folder lacks
        assert "imports no module that a data file names" in refused and "has no grid.json" in hint
        assert "Beautiful is better" not in err.out + err.err  # `this` printed the Zen when imported
    assert not planted.exists() and "planted_mod" not in sys.modules and "this" not in sys.modules
    assert snapshot(folder) == before  # nothing was written at exit 2


def test_a_results_folder_with_its_grid_is_analysed_without_any_subject(tmp_path, planted, capsys):
    folder = _results(tmp_path / "res", "planted_mod:Thing")
    grid = Grid("planted", (0,), (Axis("preprocess[0].clip_limit", (1.0, 2.0)),))
    (folder / "grid.json").write_text(json.dumps(grid.to_json()))
    assert main(["analyze", str(folder)]) == 0
    assert main(["plot", str(folder)]) == 0
    assert not planted.exists() and "planted_mod" not in sys.modules
    results = load_results(folder)
    assert [a.values for a in results.axes] == [(1.0, 2.0)] and results.sweep.name == "planted"


def test_grid_round_trips_and_refuses_what_is_not_one(tmp_path):
    sweep = parse_sweep({"name": "g", "scene": {"type": "cuboid"}, "capture": {"resolution": [[320, 240], [640, 480]]},
                         "preprocess": [{"op": "clahe", "clip_limit": [1, 2]}], "seeds": [0, 3],
                         "zip": [["capture.resolution", "preprocess[0].clip_limit"]]})
    grid = sweep.grid
    assert Grid.from_json(json.loads(json.dumps(grid.to_json())), "x") == grid
    assert grid.axes[0].values == ((320, 240), (640, 480)) and grid.seeds == (0, 3)
    for bad in ([], {"name": "g"}, {"name": "g", "seeds": ["0"], "axes": []},
                {"name": "g", "seeds": [0], "axes": [{"path": "a", "values": []}]},
                {"name": "g", "seeds": [0], "axes": [], "zip": [[1]]}):
        with pytest.raises(Exception, match="not a sweep's grid"):
            Grid.from_json(bad, "grid.json")
    (tmp_path / "grid.json").write_text("{" * 100000)
    with pytest.raises(Exception, match="not JSON"):
        read_grid(tmp_path)


def test_a_recorded_subject_resolves_builtins_and_compares_a_dotted_name_with_the_users(planted):
    assert recorded_subject("cuboid") is Cuboid
    assert recorded_subject("harness.subjects.cuboid:Cuboid", Cuboid) is Cuboid
    assert recorded_subject("harness.subjects.cuboid", Cuboid) is Cuboid
    with pytest.raises(SubjectError, match="--subject planted_mod:Thing"):
        recorded_subject("planted_mod:Thing")
    with pytest.raises(SubjectError, match="not harness.subjects.cuboid:Cuboid"):
        recorded_subject("planted_mod:Thing", Cuboid)
    with pytest.raises(SubjectError, match="not a subject"):
        recorded_subject(["cuboid"])
    with builtin_only("a saved sweep"), pytest.raises(SubjectError, match="a saved sweep names subject"):
        get_subject("planted_mod")
    assert not planted.exists()
    assert get_subject("planted_mod:Thing") is Cuboid and planted.exists()  # named by the user: imported


def _folder_naming(tmp_path, tiny_render, scene_type):
    folder = tmp_path / "render"
    shutil.copytree(tiny_render.path, folder)
    truth = json.loads((folder / "ground_truth.json").read_text())
    truth["scene"]["type"] = scene_type
    (folder / "ground_truth.json").write_text(json.dumps(truth))
    (folder / "manifest.json").unlink()
    write_manifest(folder)  # whoever edits a folder can reseal it: the checksum is not the guard
    return folder


def test_measure_imports_no_subject_a_render_folder_names(tmp_path, tiny_render, planted, capsys):
    folder = _folder_naming(tmp_path, tiny_render, "planted_mod:Thing")
    model = tiny_render.path / "gt_model"
    assert main(["measure", str(model), "--scene", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "--subject planted_mod:Thing" in err and not planted.exists() and "planted_mod" not in sys.modules
    assert main(["measure", str(model), "--scene", str(folder), "--subject", "harness.subjects.cuboid:Cuboid"]) == 2
    assert "not harness.subjects.cuboid:Cuboid" in capsys.readouterr().err and not planted.exists()
    folder = _folder_naming(tmp_path / "b", tiny_render, "this")
    assert main(["measure", str(model), "--scene", str(folder)]) == 2
    assert "Beautiful is better" not in capsys.readouterr().out


def test_a_render_folder_without_its_manifest_is_damaged_not_unchecked(tmp_path, tiny_render, capsys):
    folder = tmp_path / "render"
    shutil.copytree(tiny_render.path, folder)
    (folder / "manifest.json").unlink()
    assert main(["measure", str(tiny_render.path / "gt_model"), "--scene", str(folder)]) == 2
    assert "damaged render folder" in capsys.readouterr().err
    # The same folder whole measures (the exact model reads zero).
    assert main(["measure", str(tiny_render.path / "gt_model"), "--scene", str(tiny_render.path), "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert abs(row["mean_abs_pct_error"]) < 1e-6 and np.isfinite(row["mean_abs_pct_error"])
