"""Class 9 of the reliability issue: the rough edges a new user meets first.

`harness advise photos/` works on a bare folder, `harness render` takes --set, every argument
has help, `harness --help` says what the tool is for, and a notebook has a documented front
door: ``harness.run_sweep`` and ``harness.load_results``."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import TINY_SWEEP

import harness
from harness.analysis.advise import DEFAULT_SETTINGS
from harness.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_the_default_advice_grid_is_the_shipped_clahe_sweeps():
    shipped = yaml.safe_load((ROOT / "sweeps" / "clahe.yaml").read_text())["preprocess"]
    assert DEFAULT_SETTINGS["preprocess"] == shipped


def test_advise_on_a_bare_folder_of_photographs(tiny_render, tmp_path, monkeypatch, capsys):
    photos = tmp_path / "photos"
    photos.mkdir()
    for i, src in enumerate(sorted((tiny_render.path / "images").glob("*.png"))[:5]):
        shutil.copy(src, photos / f"DSC_{i:04d}.PNG")
    monkeypatch.chdir(tmp_path)
    assert main(["advise", "photos", "--threads", "1", "--overlap-views", "0"]) == 0
    out = capsys.readouterr().out
    assert "recommended:" in out
    advice = json.loads((tmp_path / "photos-advice" / "advice.json").read_text())  # beside the photographs
    labels = [s["setting"] for s in advice["settings"]]
    assert len(labels) == 8 and labels[0] == "clahe(clip_limit=0.0, tile_grid=8)"
    assert advice["pick"] in labels


@pytest.mark.slow
def test_render_takes_set(tmp_path, capsys):
    sweep = tmp_path / "s.yaml"
    sweep.write_text(TINY_SWEEP)
    args = ["render", str(sweep), "--out", str(tmp_path / "cache"), "--set", "capture.angle_step=90",
            "--set", "capture.resolution=[64, 48]", "--set", "capture.spp=1"]
    assert main(args) == 0
    assert "(4 views, 4 rendered" in capsys.readouterr().out
    assert main(args[:-2] + ["--set", "capture.angle_step=0"]) == 2
    assert "capture.angle_step" in capsys.readouterr().err


def test_help_says_what_the_tool_is_for_and_every_argument_has_help():
    top = subprocess.run([sys.executable, "-m", "harness.cli", "--help"], capture_output=True, text=True).stdout
    assert "image-preprocessing study for photogrammetry" in top and "no logic of its own" not in top
    assert "Exit status" in top
    from harness.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    assert set(sub.choices) >= {"sweep", "study", "render", "advise", "measure", "analyze", "plot", "cache"}
    for name, command in sub.choices.items():
        for action in command._actions:
            if action.dest != "help":
                assert action.help, (name, action.dest)


@pytest.mark.slow
def test_the_python_front_door(tmp_path):
    sweep = tmp_path / "tiny.yaml"
    sweep.write_text(TINY_SWEEP)
    outcome = harness.run_sweep(sweep, out=tmp_path / "out", cache=tmp_path / "cache",
                                set=["capture.resolution=[320, 240]"])
    assert outcome.ran == 1 and outcome.table["status"].tolist() == ["ok"]
    r = harness.load_results(tmp_path / "out")
    assert r.table["cell_id"].tolist() == outcome.table["cell_id"].tolist()
    assert r.table.loc[0, "mean_abs_pct_error"] == pytest.approx(outcome.table.loc[0, "mean_abs_pct_error"])
    assert r.sweep.name == "tiny" and r.axes == ()
    with pytest.raises(harness.ConfigError, match="not found"):
        harness.load_results(tmp_path)
    # The same sweep as a dict: the same cell, read from the cache (nothing is recomputed).
    again = harness.run_sweep(yaml.safe_load(TINY_SWEEP), out=tmp_path / "out-dict", cache=tmp_path / "cache",
                              set=["capture.resolution=[320, 240]"])
    assert again.table["cell_id"].tolist() == outcome.table["cell_id"].tolist()
    assert again.table.loc[0, "mean_abs_pct_error"] == outcome.table.loc[0, "mean_abs_pct_error"]
    import matplotlib

    backend = matplotlib.get_backend()
    analysis = harness.analyze(tmp_path / "out")
    assert analysis.report.is_file() and matplotlib.get_backend() == backend


def test_shipped_sweeps_are_found_by_name_from_any_folder(tmp_path, monkeypatch, capsys):
    from harness.shipped import shipped_dir, sweep_file

    monkeypatch.chdir(tmp_path)
    assert sweep_file("quick") == shipped_dir("sweeps") / "quick.yaml" == sweep_file("quick.yaml")
    assert sweep_file("no-such-sweep") == Path("no-such-sweep")  # its reader says it is missing
    (tmp_path / "quick.yaml").write_text(TINY_SWEEP)
    assert sweep_file("quick.yaml") == Path("quick.yaml")  # a file here comes first
    assert main(["sweep", "quick", "--dry-run"]) == 0  # the shipped one: "quick" names no file here
    assert "sweep quick: 4 cells, rig clean" in capsys.readouterr().out
    assert main(["sweeps"]) == 0
    listed = capsys.readouterr().out
    assert "quick " in listed and "dino " in listed and "a small sweep through every stage" in listed
    assert main(["init", "mine"]) == 0
    assert (tmp_path / "mine" / "sweeps" / "quick.yaml").read_bytes() == (shipped_dir("sweeps") / "quick.yaml").read_bytes()
    assert (tmp_path / "mine" / "rigs" / "paper.yaml").is_file() and (tmp_path / "mine" / "scenes" / "cuboid-paper.yaml").is_file()
    capsys.readouterr()
    # The copies run from where they are (their presets and rigs found beside them or shipped).
    assert main(["sweep", "mine/sweeps/dino.yaml", "--dry-run"]) == 0
    assert main(["init", "mine"]) == 2  # nothing is overwritten
    assert "would overwrite" in capsys.readouterr().err
    (tmp_path / "afile").write_text("x")
    for dest in ("afile", "afile/sub"):  # a file where the folder would go: bad input, not a fault
        assert main(["init", dest]) == 2
        assert "is a file, not a folder" in capsys.readouterr().err
    assert (tmp_path / "afile").read_text() == "x"


def test_the_version_has_one_home():
    from importlib.metadata import version

    from harness._version import __version__

    out = subprocess.run([sys.executable, "-m", "harness.cli", "--version"], capture_output=True, text=True)
    assert out.stdout.strip() == f"harness {__version__}" == f"harness {harness.__version__}"
    assert version("photogrammetry-harness") == __version__


@pytest.mark.slow
def test_the_quickstart_notebook_runs_in_a_kernel_without_a_warning(tmp_path):
    """examples/quickstart.ipynb, executed by a real Jupyter kernel in a folder of its own: every
    cell runs, nothing writes to stderr (no warning), and the figure cell shows a PNG."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert not [o for o in outputs if o.output_type == "stream" and o.name == "stderr"], "a warning or a log line"
    assert any("image/png" in o.get("data", {}) for o in outputs)
    assert (tmp_path / "results" / "quick" / "results.csv").is_file()
