"""A sweep run as a race (harness sweep --search race, issue 32): the race's rounds run through
the sweep engine into one table; a stopped search resumes from the recorded cells."""

import json

import pandas as pd
import pytest

from harness.cli import main


@pytest.mark.slow
def test_a_race_drops_a_failing_setting_and_resolves_in_fewer_cells(tmp_path, capsys):
    """failure-demo over 3 seeds: 90 degrees fails on both first seeds and is dropped; 15
    degrees alone survives, resolved, so the third seed is never run: 4 of 6 cells."""
    args = ["sweep", "failure-demo", "--set", "seeds=[0, 1, 2]", "--set", "capture.resolution=[320, 240]",
            "--set", "capture.spp=4", "--search", "race", "--out", str(tmp_path / "out"),
            "--cache", str(tmp_path / "cache"), "--no-progress"]
    assert main(args) == 0
    assert "race resolved after 2 of 3 seeds, 4 of 6 cells" in capsys.readouterr().out
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    assert len(table) == 4 and set(table["seed"]) == {0, 1}
    doc = json.loads((tmp_path / "out" / "search.json").read_text())
    assert doc["stop_reason"] == "resolved" and doc["survivors"] == ["capture.angle_step=15.0"]
    assert doc["rounds"][1]["failed"] == [1] and doc["cells"] == 4 and doc["grid_cells"] == 6
    # Started again, the race replays the recorded cells and runs none.
    assert main(args) == 0
    assert "4 of 6 cells" in capsys.readouterr().out
    assert len(pd.read_csv(tmp_path / "out" / "results.csv")) == 4
    # The analysis reads the searched table as any other, and says what the race left out.
    assert main(["-q", "analyze", str(tmp_path / "out")]) == 0
    report = (tmp_path / "out" / "analysis" / "report.md").read_text()
    assert "This table was made by a race (`search.json`): 4 of the grid's 6 cells" in report


def test_a_race_needs_seeds_and_settings(tmp_path, capsys):
    base = ["sweep", "quick", "--search", "race", "--out", str(tmp_path / "o"), "--cache", str(tmp_path / "c")]
    assert main([*base, "--set", "seeds=[0]"]) == 2
    assert "a race needs at least 2" in capsys.readouterr().err
    for bad, said in ((["--search-first", "1"], "--search-first 1"), (["--search-budget", "0"], "--search-budget 0")):
        assert main([*base, *bad]) == 2
        err = capsys.readouterr().err
        assert said in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()  # nothing written


def test_a_search_reads_a_failed_or_empty_cell_as_nan_never_as_a_number():
    import math

    from harness.analysis.search import cell_error

    assert cell_error({"status": "ok", "e": 0.25}, "e") == 0.25
    assert cell_error({"status": "ok", "e": "0.5"}, "e") == 0.5
    for row in ({"status": "failed", "e": 0.1}, {"status": "ok"}, {"status": "ok", "e": None},
                {"status": "ok", "e": float("inf")}, {"status": "ok", "e": "n/a"}, {}):
        assert math.isnan(cell_error(row, "e")), row
