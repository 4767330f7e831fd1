"""A cell's stages as a list run by one loop: each gets its own options, the first that raises
ends the cell as a failed row naming it, and a fault of the machine is never a row."""

import errno

import pytest

from harness.engine import cell as cell_module
from harness.engine.cell import STAGES, Stage, _run_stages
from harness.errors import EnvironmentFault
from harness.options import CaptureOptions, MeasurementOptions, ReconstructionOptions
from harness.store.layout import Layout
from harness.sweep.parser import parse_sweep


@pytest.fixture
def one(tmp_path):
    sweep = parse_sweep({"name": "s", "scene": {"type": "cuboid"}, "capture": {"resolution": [64, 48]},
                         "preprocess": [{"op": "clahe", "clip_limit": 2.0}]})
    layout = Layout(tmp_path / "results", tmp_path / "cache")
    layout.cell_dir(sweep.cells[0].cell_id).mkdir(parents=True)
    return sweep.cells[0], layout


def test_the_stages_run_in_order_each_with_its_own_options():
    assert [s.name for s in STAGES] == ["capture", "preprocess", "reconstruction", "dense", "measurement"]
    assert [s.section for s in STAGES] == ["capture", "preprocess", "reconstruction", "dense", "measurement"]


def test_each_stage_gets_its_options_and_the_first_failure_names_its_stage(one, monkeypatch):
    cell, layout = one
    seen = []

    def record(state, options):
        seen.append(type(options).__name__ if not isinstance(options, tuple) else [s.op for s in options])
        state.row[f"ran_{len(seen)}"] = True

    def fail(state, options):
        raise ValueError("no features in any image")

    monkeypatch.setattr(cell_module, "STAGES", (Stage("capture", "capture", record),
                                                Stage("preprocess", "preprocess", record),
                                                Stage("reconstruction", "reconstruction", fail),
                                                Stage("measurement", "measurement", record)))
    row = _run_stages(cell, layout, None)
    assert seen == ["CaptureOptions", ["clahe"]]  # the measurement never ran
    assert (row["status"], row["failure_stage"], row["failure_kind"]) == ("failed", "reconstruction", "scientific")
    assert row["failure_reason"] == "ValueError: no features in any image"
    assert row["ran_1"] and row["ran_2"] and "ran_3" not in row
    assert "ValueError" in (layout.cell_dir(cell.cell_id) / "traceback.txt").read_text()
    assert isinstance(cell.config.capture, CaptureOptions)
    assert isinstance(cell.config.reconstruction, ReconstructionOptions)
    assert isinstance(cell.config.measurement, MeasurementOptions)


def test_a_full_disk_in_a_stage_is_a_fault_not_a_row(one, monkeypatch):
    cell, layout = one

    def full(state, options):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(cell_module, "STAGES", (Stage("capture", "capture", full),))
    with pytest.raises(EnvironmentFault, match="stage capture: OSError"):
        _run_stages(cell, layout, None)


def test_the_progress_note_never_reads_nan_percent():
    from harness.engine.schedule import progress_note

    ok = {"status": "ok", "mean_abs_pct_error": 0.4242}
    failed = {"status": "failed", "failure_stage": "mapping", "mean_abs_pct_error": None}
    unmeasured = {"status": "ok", "mean_abs_pct_error": float("nan")}
    assert progress_note(ok, [ok, failed]) == "1 ok, 1 failed; last mean |%E| 0.42 %"
    assert progress_note(failed, [ok, failed]) == "1 ok, 1 failed; last failed at mapping"
    assert progress_note(unmeasured, [unmeasured]) == "1 ok, 0 failed; last ok (no length measured)"
    dense = {**unmeasured, "dense_mean_abs_pct_error": 0.304}  # the sparse model has no length, the dense does
    assert progress_note(dense, [dense]) == "1 ok, 0 failed; last mean |%E| 0.30 % (dense)"
    assert progress_note({**ok, "dense_mean_abs_pct_error": 0.9}, [ok]).endswith("0.42 %")  # sparse first
    assert "nan" not in progress_note({"status": "failed"}, [{"status": "failed"}])
