"""Benchmarks print figures rather than assert timings; these smoke runs keep them from rotting."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_integrity_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/integrity.py", "--views", "3", "--scale", "0.001"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "| one verification |" in proc.stdout and "capture of 3 views" in proc.stdout


@pytest.mark.slow
def test_advise_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/advise.py", "--resolution", "160", "120", "--settings", "2"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.count("advise, 2 settings x 3 images") == 2


@pytest.mark.slow
def test_sweep_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/sweep.py", "--resolution", "320", "240", "--angles", "30"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for line in ("1. cached, 1 job", "2. naive per-cell pipeline", "same numbers as the cached sweep: True",
                 "3. cached, 2 jobs", "4. rerun of the finished sweep", "0 cells run"):
        assert line in proc.stdout, (line, proc.stdout)


@pytest.mark.slow
def test_capture_assistant_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/capture_assistant.py", "--resolution", "240", "180",
                           "--step", "6"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for line in ("rendered 67 frames at 240 x 180", "frames per second:", "keyframes:", "stopped:", "flagged frames:"):
        assert line in proc.stdout, (line, proc.stdout)


@pytest.mark.slow
def test_dense_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/dense.py", "--resolution", "320", "240", "--angle", "15"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for line in ("| SIFT extraction (1 thread) |", "| dense: all (with writing dense.ply) |",
                 "dense stage alone in a child process", "peak resident memory"):
        assert line in proc.stdout, (line, proc.stdout)


@pytest.mark.slow
def test_paper_cell_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/paper_cell.py", "--resolution", "160", "120", "--views", "2",
                           "--subjects", "cuboid"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for line in ("| render: radiance passes |", "| render: ground-truth passes |", "| capture: sensor model |",
                 "| capture: all (sensor model, reading and writing) |", "cache per view: renders",
                 "peak resident memory"):
        assert line in proc.stdout, (line, proc.stdout)
    assert proc.stdout.count("capture only") == 2  # the cuboid on both rigs
    assert "cuboid on the clean rig" in proc.stdout and "cuboid on the paper rig" in proc.stdout


def test_rig_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/rig.py", "--resolution", "96", "72", "--views", "1",
                           "--subjects", "cuboid", "--reference-spp", "32", "--grain-resolution", "96", "72"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| cuboid |" in proc.stdout and "paper / clean" in proc.stdout
    for row in ("| before: a render per light (4 samples a box) |", "| one render, 2 samples a box |"):
        assert row in proc.stdout, (row, proc.stdout)


def test_the_race_replays_a_committed_table(tmp_path):
    """clahe-2048: 8 clip limits x 3 seeds all within the scatter: the race drops nothing and
    measures every cell; its pick is in the full grid's equivalence set (all 8)."""
    out = tmp_path / "replay.md"
    proc = subprocess.run([sys.executable, "scripts/replay_search.py", "docs/results/clahe-2048", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    import json

    (row,) = json.loads(out.with_suffix(".json").read_text())
    assert (row["cells"], row["grid_cells"], row["stop"]) == (24, 24, "trials spent")
    assert row["pick_in_grid_set"] and row["survivors_are_grid_set"] and len(row["grid_equivalent"]) == 8
    assert "| clahe-2048 (sparse) | preprocess[0].clip_limit |" in out.read_text()


def test_a_tpe_search_replays_on_a_committed_table(tmp_path):
    """angle-2048: 8 ordered angles x 3 seeds, the grid's equivalence set 3-15 degrees; TPE
    measuring 4 of the 8 picks in it on every sampler seed."""
    out = tmp_path / "tpe.md"
    proc = subprocess.run([sys.executable, "scripts/replay_search.py", "--search", "tpe", "docs/results/angle-2048",
                           "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    import json

    (row,) = json.loads(out.with_suffix(".json").read_text())
    assert (row["settings"], row["measured"], row["cells"], row["grid_cells"], row["as"]) == (8, 4, 12, 24, "ordered")
    assert row["tpe_in_set"] == row["runs"] == 10 and row["tpe_regret"] <= row["random_regret"]
    assert "| angle-2048 (dense) | capture.angle_step |" in out.read_text()


def test_the_tpe_replay_scores_its_picks_against_the_grid():
    """A hand-made table: setting 2 best by far, 3 failing on a trial; half the settings (3 of 5)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from replay_search import tpe_replay

    m = np.array([[3.0, 2.0, 0.5, np.nan, 2.5], [3.1, 2.1, 0.6, 1.0, 2.4], [2.9, 1.9, 0.4, 1.1, 2.6]])
    row = tpe_replay([1, 2, 3, 4, 5], m)
    assert row["grid_set"] == [2] and row["measured"] == 3 and row["cells"] == 9 and row["grid_cells"] == 15
    # The random draws of seeds 0-9 are [2 4 3] [4 0 1] [2 4 3] [4 2 1] [2 4 0] [4 3 1] [2 4 0] [2 0 4]
    # [3 0 1] [4 3 0]: six hold setting 2; the other four pick 1, 1 (3 failed), 1 and 4, at 2.0, 2.0,
    # 2.0 and 2.5 against the best's 0.5: mean regret (1.5 + 1.5 + 1.5 + 2.0) / 10 = 0.65.
    assert (row["random_in_set"], row["random_regret"], row["random_no_pick"]) == (6, 0.65, 0)
    assert row["tpe_no_pick"] == 0 and 0 <= row["tpe_in_set"] <= 10 and row["tpe_regret"] >= 0


def test_the_early_rules_are_scored_out_of_sample_on_committed_tables(tmp_path):
    out = tmp_path / "predictors.md"
    proc = subprocess.run([sys.executable, "scripts/evaluate_predictors.py", "docs/results/clahe-2048",
                           "docs/results/transfer-2048", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    import json

    from harness.analysis.predictors import COUNT_RULES, RULES

    data = json.loads(out.with_suffix(".json").read_text())
    assert set(data["rules"]) >= {"paper", "max-inliers", "max-pct-inliers"}
    folds = data["leave_one_out"]["sweep"]["folds"]
    assert [f["fold"] for f in folds] == ["clahe-2048", "transfer-2048"]
    text = out.read_text()
    assert ": 6 trials (a seed of an axis of a sweep) from 2 sweeps and 1 subjects" in text
    assert "Leave one sweep out" in text and "Leave one subject out" in text
    # both folders' cells gave the first images' geometry (early_geometry.csv beside each table):
    # every rule is compared on the same six trials there, the count rules alone on every trial
    assert set(data["rules"]) == set(COUNT_RULES)
    geometry = data["geometry"]
    assert geometry["sweeps"] == ["clahe-2048", "transfer-2048"] and set(geometry["rules"]) == set(RULES)
    assert geometry["rules"]["max-mini-track"]["cases"] == 6
    assert [f["fold"] for f in geometry["leave_one_out"]["sweep"]["folds"]] == ["clahe-2048", "transfer-2048"]


def test_calibration_table_joins_folders_and_says_what_is_unmeasurable(tmp_path):
    """Two results folders (a sweep run one subject at a time) make one table: mean +- sample
    standard deviation over the seeds, an unmeasurable sparse error said so, the paper's 1.85 %."""
    cols = "scene,seed,rig,first3_features,first3_pct_inliers,mean_abs_pct_error,dense_mean_abs_pct_error\n"
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "results.csv").write_text(cols + "cuboid-paper,0,paper,1000,90,,1.0\n"
                                                       "cuboid-paper,1,paper,1200,94,,2.0\n")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "results.csv").write_text(cols + "dragonfly-paper,0,paper,3000,98,1.5,\n")
    # One scene, not swept: no scene column; the saved sweep names the subject.
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "results.csv").write_text("seed,rig,first3_features,mean_abs_pct_error\n1,paper,3200,2.5\n")
    (tmp_path / "c" / "sweep.yaml").write_text("name: calibration\nscene: {type: dragonfly, body_contrast: 1.0}\n")
    out = tmp_path / "calibration.md"
    proc = subprocess.run([sys.executable, "scripts/calibration_table.py", str(tmp_path / "a"), str(tmp_path / "b"),
                           str(tmp_path / "c"), "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert "**cuboid** (seeds 0, 1; rig paper)" in text and "**dragonfly** (seeds 0, 1; rig paper)" in text
    assert "| features per image (first 3) | 1100 +- 141 |" in text  # std of 1000, 1200 = 141.4
    assert "| % inliers (first 3) | 92.0 +- 2.8 |" in text
    assert "| mean \\|%E\\|, sparse points | unmeasurable |" in text
    assert "| mean \\|%E\\|, dense cloud | 1.50 +- 0.71 |" in text
    assert "| mean \\|%E\\|, sparse points | 2.00 +- 0.71 | 1.85 % (Table I, unfiltered) |" in text
    # A folder that is not a results folder, or a saved sweep that is not YAML: said, exit 2.
    (tmp_path / "c" / "sweep.yaml").write_text("scene: [unclosed\n")
    for folder in (tmp_path / "c", tmp_path / "missing"):
        proc = subprocess.run([sys.executable, "scripts/calibration_table.py", str(folder)], cwd=ROOT,
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and "not a results folder" in proc.stderr and "Traceback" not in proc.stderr


def test_a_malformed_geometry_table_is_refused(tmp_path):
    """early_geometry.csv beside a table may come from someone else: a broken one is refused
    with its path, exit 2, and nothing is written."""
    import shutil

    folder = tmp_path / "transfer-2048"
    shutil.copytree(ROOT / "docs" / "results" / "transfer-2048", folder)
    out = tmp_path / "predictors.md"
    for bad in ("cell_id,seed\n", "\x00\x01 not a table", None):
        extra = folder / "early_geometry.csv"
        extra.unlink()
        if bad is None:
            os.mkfifo(extra)  # would block a plain read
        else:
            extra.write_text(bad)
        proc = subprocess.run([sys.executable, "scripts/evaluate_predictors.py", str(folder), "--out", str(out)],
                              cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stderr[-2000:]
        assert "early_geometry.csv" in proc.stderr and "Traceback" not in proc.stderr
        assert not out.exists()
