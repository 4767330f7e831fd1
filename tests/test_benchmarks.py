"""Benchmarks print figures rather than assert timings; these smoke runs keep them from rotting."""

import subprocess
import sys
from pathlib import Path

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
