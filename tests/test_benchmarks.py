"""Benchmarks print figures rather than assert timings; these smoke runs keep them from rotting."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_integrity_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/integrity.py", "--views", "3", "--scale", "0.001"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "| one verification |" in proc.stdout and "capture of 3 views" in proc.stdout


def test_advise_benchmark_runs_at_tiny_size():
    proc = subprocess.run([sys.executable, "benchmarks/advise.py", "--resolution", "160", "120", "--settings", "2"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.count("advise, 2 settings x 3 images") == 2
