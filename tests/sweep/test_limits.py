"""Class 5 of the reliability issue: sizes are checked before anything is expanded.

A sweep's cells and views are counted arithmetically, the YAML document's expanded size is
bounded (aliases included), and messages are capped, so a few hundred hostile bytes cost
milliseconds and a short message, never minutes or megabytes."""

import subprocess
import sys
import textwrap
import time

import pytest

from harness.cli import main
from harness.errors import MAX_PROBLEMS, ConfigError
from harness.sweep.grid import Limits
from harness.sweep.parser import load_sweep


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def write(sandbox, text, name="s.yaml"):
    p = sandbox / name
    p.write_text(textwrap.dedent(text))
    return p


def test_an_angle_step_of_thousands_of_views_is_refused_at_once(sandbox, capsys):
    p = write(sandbox, "name: s\nscene: {type: cuboid}\ncapture: {angle_step: 0.001}\n")
    t0 = time.perf_counter()
    assert main(["sweep", str(p), "--dry-run"]) == 2
    assert time.perf_counter() - t0 < 2
    err = capsys.readouterr().err
    assert "capture.angle_step: 0.001 degrees gives 360000 views" in err and "--max-views 360000" in err
    assert not (sandbox / "results").exists()
    p = write(sandbox, "name: s\nscene: {type: cuboid}\ncapture: {angle_step: 0.4}\n")
    assert main(["sweep", str(p), "--dry-run"]) == 2
    assert "--max-views 900" in capsys.readouterr().err
    assert main(["sweep", str(p), "--dry-run", "--max-views", "900"]) == 0  # the limit is the user's to raise
    assert "views=900" in capsys.readouterr().out


def test_ten_axes_of_ten_values_are_counted_not_expanded(sandbox, capsys):
    axes = {"capture": ["fov_deg", "elevation_deg", "spp", "noise", "exposure", "distance_mm"],
            "scene": ["texture_contrast", "texture_scale_mm", "albedo", "texture_seed"]}
    lines = ["name: s", "scene:", "  type: cuboid"]
    lines += [f"  {k}: [{', '.join(str(0.1 + 0.05 * i) if k != 'texture_seed' else str(i) for i in range(10))}]"
              for k in axes["scene"]]
    start = {"fov_deg": 20, "elevation_deg": 10, "spp": 1, "noise": 0, "exposure": 1, "distance_mm": 200}
    step = {"noise": 0.01}
    lines += ["capture:"] + [f"  {k}: [{', '.join(str(start[k] + step.get(k, 1) * i) for i in range(10))}]"
                             for k in axes["capture"]]
    p = write(sandbox, "\n".join(lines) + "\n")
    t0 = time.perf_counter()
    assert main(["sweep", str(p), "--dry-run"]) == 2
    assert time.perf_counter() - t0 < 5
    err = capsys.readouterr().err
    assert "the grid has 10000000000 cells" in err and "--max-cells" in err
    assert len(err) < 2000


def test_a_grid_just_over_a_raised_limit(sandbox):
    p = write(sandbox, "name: s\nscene: {type: cuboid}\ncapture: {angle_step: [10, 20, 30]}\nseeds: [0, 1]\n")
    assert len(load_sweep(p).cells) == 6
    with pytest.raises(ConfigError, match="the grid has 6 cells"):
        load_sweep(p, limits=Limits(max_cells=5))


def test_a_yaml_alias_bomb_is_refused_in_milliseconds_with_one_line(sandbox):
    bomb = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    bomb += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
    p = write(sandbox, "\n".join(bomb) + "\nname: s\nscene: {type: cuboid}\ncapture: {angle_step: *a8}\n")
    assert p.stat().st_size < 1000
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "sweep", str(p), "--dry-run"],
                          capture_output=True, text=True, timeout=60, cwd=sandbox)
    assert proc.returncode == 2
    assert time.perf_counter() - t0 < 20  # the interpreter's start and imports, not the bomb
    assert "expands to more than 100000 values" in proc.stderr
    assert len(proc.stderr) < 500 and "Traceback" not in proc.stderr


def test_repeated_problems_are_capped(sandbox, capsys):
    values = ", ".join(["-1"] * 500)
    p = write(sandbox, f"name: s\nscene: {{type: cuboid}}\ncapture: {{fov_deg: [{values}]}}\n")
    assert main(["sweep", str(p), "--dry-run"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == MAX_PROBLEMS + 1 and err[-1] == f"... and {500 - MAX_PROBLEMS} more problems"


def test_a_huge_value_is_quoted_short(sandbox, capsys):
    p = write(sandbox, "name: s\nscene: {type: cuboid, texture: " + "x" * 5000 + "}\n")
    assert main(["sweep", str(p), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "scene.texture" in err and len(err) < 400


def test_a_sweep_file_over_a_megabyte_is_refused_unread(sandbox, capsys):
    p = sandbox / "big.yaml"
    p.write_text("name: s\n# " + "x" * (1 << 20) + "\n")
    assert main(["sweep", str(p), "--dry-run"]) == 2
    assert "a sweep file is at most 1048576 bytes" in capsys.readouterr().err


def test_deep_nesting_and_huge_resolutions(sandbox, capsys):
    p = write(sandbox, "name: s\nscene: {type: cuboid}\ncapture: {resolution: [16384, 16384]}\n")
    assert main(["sweep", str(p), "--dry-run"]) == 2
    assert "268 Mpx per view" in capsys.readouterr().err
    p = write(sandbox, "name: s\nscene: {type: cuboid}\nzip: " + "[" * 40 + "]" * 40 + "\n")
    assert main(["sweep", str(p), "--dry-run"]) == 2
    assert "nested deeper than 32" in capsys.readouterr().err


def test_bad_limits_are_refused(sandbox, capsys):
    p = write(sandbox, "name: s\nscene: {type: cuboid}\n")
    assert main(["sweep", str(p), "--dry-run", "--max-cells", "0"]) == 2
    assert "--max-cells 0: expected an integer >= 1" in capsys.readouterr().err
