"""The package as a researcher installs it: a wheel built from this tree, installed into a fresh
virtual environment in a folder outside the clone, runs a shipped sweep by name and analyses it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _wheel(tmp_path: Path) -> Path:
    out = tmp_path / "wheel"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(out)],
                   check=True, capture_output=True, text=True, cwd=tmp_path)
    (wheel,) = out.glob("photogrammetry_harness-*.whl")
    return wheel


@pytest.mark.slow
def test_the_wheel_carries_the_shipped_files_and_runs_the_quick_sweep_anywhere(tmp_path):
    wheel = _wheel(tmp_path)
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    for shipped in ("harness/_shipped/sweeps/quick.yaml", "harness/_shipped/rigs/paper.yaml",
                    "harness/_shipped/scenes/cuboid-paper.yaml", "harness/_shipped/scenes/photos/dinoSparseRing/dinoSR0001.png",
                    "harness/_shipped/scenes/photos/dinoSparseRing/truth/images.txt"):
        assert shipped in names, shipped
    assert not any("__pycache__" in n for n in names)
    env = tmp_path / "env"
    subprocess.run([sys.executable, "-m", "venv", str(env)], check=True)
    python = env / "bin" / "python"
    site = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # The libraries come from this environment (no network, no second copy of numpy); harness
    # itself only from the wheel: this environment's own harness is an editable finder that a
    # path named in a .pth file does not run.
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([python, "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)], check=True)
    elsewhere = tmp_path / "somewhere-else"
    elsewhere.mkdir()
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "HARNESS_CACHE", "VIRTUAL_ENV")}
    where = subprocess.run([python, "-c", "import harness; print(harness.__file__)"], cwd=elsewhere, env=clean,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where).is_relative_to(site) and not Path(where).is_relative_to(ROOT)

    def harness(*args):
        return subprocess.run([env / "bin" / "harness", *args], cwd=elsewhere, env=clean, capture_output=True,
                              text=True, timeout=900)

    listed = harness("sweeps")
    assert listed.returncode == 0 and "quick " in listed.stdout and str(site) in listed.stdout
    ran = harness("sweep", "quick", "--no-progress")
    assert ran.returncode == 0, ran.stderr[-3000:]
    table = (elsewhere / "results" / "quick" / "results.csv").read_text().splitlines()
    assert len(table) == 1 + 4  # the header and the quick sweep's 4 cells
    analysed = harness("analyze", "results/quick")
    assert analysed.returncode == 0, analysed.stderr[-3000:]
    summary = json.loads((elsewhere / "results" / "quick" / "analysis" / "summary.json").read_text())
    assert summary["cells"] == 4 and summary["ok"] >= 1
    # The cross-sweep analyses are the installed package's too, not scripts of the repository.
    pooled = harness("evaluate", "agreement", "results/quick/analysis")
    assert pooled.returncode == 0 and "| quick | quick |" in pooled.stdout, pooled.stderr[-3000:]
    assert harness("evaluate", "race", "results/quick").returncode == 0
    assert harness("init", "mine").returncode == 0 and (elsewhere / "mine" / "sweeps" / "dino.yaml").is_file()
    assert harness("sweep", "mine/sweeps/dino.yaml", "--dry-run").returncode == 0  # its photographs are shipped
