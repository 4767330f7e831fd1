"""One small end-to-end sweep through the command line: render, preprocess, reconstruct,
measure, table; a clean capture that works and a 90-degree step that fails as a row."""

import json
import math
import textwrap

import numpy as np
import pandas as pd
import pytest

from harness.cli import main

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e")
    sweep = root / "e2e.yaml"
    sweep.write_text(textwrap.dedent("""
        name: e2e
        scene: {type: cuboid, size_mm: [60, 40, 30]}
        capture: {angle_step: [15, 90], resolution: [480, 360], spp: 4, noise: 0.005}
        preprocess:
          - {op: convolution, kernel: 1}
        reconstruction: {matcher: sequential, overlap: 3}
        seeds: [0]
    """))
    out, cache = root / "out", root / "cache"
    args = ["sweep", str(sweep), "--out", str(out), "--cache", str(cache), "--no-progress"]
    assert main(args) == 0
    return sweep, out, cache, args


def test_table_has_a_row_per_cell_in_the_studys_words(sweep_run):
    _, out, _, _ = sweep_run
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 2
    for col in ("pct_error_x1", "mean_abs_pct_error", "first3_features", "first3_putative",
                "first3_inliers", "first3_pct_matched", "first3_pct_inliers", "registered",
                "n_views", "status", "failure_stage", "failure_reason", "seconds_extract",
                "seconds_map", "pycolmap_version", "mitsuba_version", "config_hash",
                "capture_angle_step", "tracks_4_6", "n_models", "mean_reproj_error_px"):
        assert col in df.columns, col
    assert (out / "sweep.yaml").exists() and (out / "resolved.json").exists()


def test_clean_capture_registers_every_view_and_measures_within_a_few_percent(sweep_run):
    _, out, _, _ = sweep_run
    ok = pd.read_csv(out / "results.csv").set_index("capture_angle_step").loc[15.0]
    assert ok["status"] == "ok"
    assert ok["registered"] == ok["n_views"] == 24
    for name in ("x1", "x2", "y2", "z1", "z2"):
        assert abs(ok[f"pct_error_{name}"]) < 3.0, name
    assert ok["first3_features"] > ok["first3_putative"] > ok["first3_inliers"] > 50
    assert 0 < ok["first3_pct_inliers"] <= 100
    # the first three views mapped alone: all three, their outer pair 30 degrees apart on the turntable
    # (a track may hold two keypoints of one image, so its length can pass 3)
    assert ok["first3_mini_registered"] == 3 and ok["first3_mini_points"] > 50
    assert 2.0 < ok["first3_mini_track_length"] < 3.1 and ok["first3_mini_reproj_px"] < 1.5
    assert 25.0 < ok["first3_tri_angle_deg"] < 35.0
    assert 0 < ok["first3_coverage_pct"] <= 100
    assert ok["mean_reproj_error_px"] < 1.5
    assert ok["median_point_error_pct_diag"] < 2.0
    cell = out / "cells" / ok["cell_id"]
    assert (cell / "colmap.log").stat().st_size > 1000  # COLMAP's log went to the file
    assert (cell / "sparse" / "0").is_dir()


def test_ninety_degree_step_is_a_failed_row_not_a_crash(sweep_run):
    _, out, _, _ = sweep_run
    bad = pd.read_csv(out / "results.csv").set_index("capture_angle_step").loc[90.0]
    assert bad["status"] == "failed"
    assert bad["failure_stage"] == "mapping"
    assert isinstance(bad["failure_reason"], str) and bad["failure_reason"]
    assert bad["n_views"] == 4
    assert bad["first3_coverage_pct"] >= 0  # the early figures are recorded where the mapping failed


def test_rerun_reuses_records_and_gives_the_same_table(sweep_run):
    _, out, _, args = sweep_run
    before = (out / "results.csv").read_text()
    assert main(args) == 0
    assert (out / "results.csv").read_text() == before


def test_changed_config_into_same_folder_is_refused(sweep_run, tmp_path):
    sweep, out, cache, _ = sweep_run
    changed = tmp_path / "e2e.yaml"
    changed.write_text(sweep.read_text().replace("noise: 0.005", "noise: 0.006"))
    assert main(["sweep", str(changed), "--out", str(out), "--cache", str(cache), "--no-progress"]) == 2


def test_measure_command_prints_table_columns(sweep_run, capsys):
    _, out, _, _ = sweep_run
    ok = pd.read_csv(out / "results.csv").set_index("capture_angle_step").loc[15.0]
    capsys.readouterr()
    assert main(["measure", ok["model_dir"], "--scene", ok["render_dir"], "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["pct_error_x1"] == pytest.approx(ok["pct_error_x1"], abs=1e-9)
    df_cols = set(pd.read_csv(out / "results.csv").columns)
    assert set(printed) <= df_cols
    assert not math.isnan(printed["mean_abs_pct_error"])


def test_advisor_reproduces_the_sweeps_first_three_statistics(sweep_run, tmp_path):
    """The advisor runs the same extraction and matching as a cell, without mapping."""
    sweep, out, cache, _ = sweep_run
    assert main(["advise", str(sweep), "--cache", str(cache), "--out", str(tmp_path), "--overlap-views", "0"]) == 0
    advice = pd.read_csv(tmp_path / "advice.csv").iloc[0]
    cell = pd.read_csv(out / "results.csv").set_index("capture_angle_step").loc[15.0]
    for stat in ("features", "putative", "inliers", "pct_matched", "pct_inliers"):
        assert advice[stat] == pytest.approx(cell[f"first3_{stat}"], rel=1e-9), stat


def test_analyze_and_plot_a_real_sweep(sweep_run):
    _, out, _, _ = sweep_run
    assert main(["analyze", str(out)]) == 0
    summary = json.loads((out / "analysis" / "summary.json").read_text())
    (axis,) = summary["axes"]
    assert axis["lowest_error_value"] == 15.0  # the 90-degree cell failed
    assert summary["failed"] == 1
    assert (out / "analysis" / "figures" / "paper_capture_angle_step.pdf").exists()
    # The page draws the real cell in the truth's frame: its cameras on their true centres and the
    # render's true surface beside its points.
    page = (out / "analysis" / "report.html").read_text()
    views = json.loads(page.split('<script type="application/json" id="views">')[1].split("</script>")[0])
    (view,) = views  # the failed cell has no model
    assert view["scan_name"] == "true surface (render)" and len(view["scan"][0]) > 100
    apexes = np.array(view["frusta"], dtype=float).T[::18][: view["cameras"]]
    nearest = np.linalg.norm(apexes[:, None] - np.array(view["truth_centres"], float).T[None], axis=2).min(axis=1)
    assert np.median(nearest) < 2.0  # mm: a registered camera sits on its true centre
