"""`harness evaluate`: what several sweeps say together, on the committed tables: a race and a
TPE search replayed on full grids, the early rules scored out of sample, the paper's rule
pooled; and other people's files refused with their path, exit 2, nothing written."""

import json
import os
import shutil
from pathlib import Path

import numpy as np

from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"


def test_the_race_replays_a_committed_table(tmp_path):
    """clahe-2048: 8 clip limits x 3 seeds all within the scatter: the race drops nothing and
    measures every cell; its pick is in the full grid's equivalence set (all 8)."""
    out = tmp_path / "replay.md"
    assert main(["-q", "evaluate", "race", str(RESULTS / "clahe-2048"), "--out", str(out)]) == 0
    (row,) = json.loads(out.with_suffix(".json").read_text())
    assert (row["cells"], row["grid_cells"], row["stop"]) == (24, 24, "trials spent")
    assert row["pick_in_grid_set"] and row["survivors_are_grid_set"] and len(row["grid_equivalent"]) == 8
    text = out.read_text()
    assert "| clahe-2048 (sparse) | `preprocess[0].clip_limit` | - | 8 x 3 | 24 / 24 (100 %) | 0 |" in text
    assert "`harness evaluate race " in text  # the command that made it


def test_a_tpe_search_replays_on_a_committed_table(tmp_path):
    """angle-2048: 8 ordered angles x 3 seeds, the grid's equivalence set 3-15 degrees; TPE
    measuring 4 of the 8 picks in it on every sampler seed."""
    out = tmp_path / "tpe.md"
    assert main(["-q", "evaluate", "tpe", str(RESULTS / "angle-2048"), "--out", str(out)]) == 0
    (row,) = json.loads(out.with_suffix(".json").read_text())
    assert (row["settings"], row["measured"], row["cells"], row["grid_cells"], row["as"]) == (8, 4, 12, 24, "ordered")
    assert row["tpe_in_set"] == row["runs"] == 10 and row["tpe_regret"] <= row["random_regret"]
    assert "| angle-2048 (dense) | `capture.angle_step` |" in out.read_text()


def test_the_tpe_replay_scores_its_picks_against_the_grid():
    """A hand-made table: setting 2 best by far, 3 failing on a trial; half the settings (3 of 5)."""
    from harness.analysis.replay import tpe_replay

    m = np.array([[3.0, 2.0, 0.5, np.nan, 2.5], [3.1, 2.1, 0.6, 1.0, 2.4], [2.9, 1.9, 0.4, 1.1, 2.6]])
    row = tpe_replay([1, 2, 3, 4, 5], m)
    assert row["grid_set"] == [2] and row["measured"] == 3 and row["cells"] == 9 and row["grid_cells"] == 15
    # The random draws of seeds 0-9 are [2 4 3] [4 0 1] [2 4 3] [4 2 1] [2 4 0] [4 3 1] [2 4 0] [2 0 4]
    # [3 0 1] [4 3 0]: six hold setting 2; the other four pick 1, 1 (3 failed), 1 and 4, at 2.0, 2.0,
    # 2.0 and 2.5 against the best's 0.5: mean regret (1.5 + 1.5 + 1.5 + 2.0) / 10 = 0.65.
    assert (row["random_in_set"], row["random_regret"], row["random_no_pick"]) == (6, 0.65, 0)
    assert row["tpe_no_pick"] == 0 and 0 <= row["tpe_in_set"] <= 10 and row["tpe_regret"] >= 0


def test_the_early_rules_are_scored_out_of_sample_on_committed_tables(tmp_path):
    from harness.analysis.predictors import COUNT_RULES, RULES

    out = tmp_path / "predictors.md"
    assert main(["-q", "evaluate", "rules", str(RESULTS / "clahe-2048"), str(RESULTS / "transfer-2048"),
                 "--out", str(out)]) == 0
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


def test_the_committed_derived_results_regenerate_to_the_same_numbers(tmp_path, monkeypatch):
    """The committed search replays and rule scores, remade from the committed tables by the
    command each names, read the same (the Markdown and the JSON beside it)."""
    monkeypatch.chdir(ROOT)  # the commands name the folders from the repository's root
    for kind, name in (("race", "search-replay/replay"), ("rules", "predictors/predictors")):
        committed = RESULTS / f"{name}.md"
        command = committed.read_text().split("`harness evaluate ", 1)[1].split("`", 1)[0].split()
        assert command[0] == kind
        out = tmp_path / f"{kind}.md"
        assert main(["-q", "evaluate", *command, "--out", str(out)]) == 0
        assert json.loads(out.with_suffix(".json").read_text()) == json.loads((RESULTS / f"{name}.json").read_text())
        assert out.read_text() == committed.read_text()


def test_a_malformed_geometry_table_is_refused(tmp_path, capsys):
    """early_geometry.csv beside a table may come from someone else: a broken one is refused
    with its path, exit 2, and nothing is written."""
    folder = tmp_path / "transfer-2048"
    shutil.copytree(RESULTS / "transfer-2048", folder)
    out = tmp_path / "predictors.md"
    for bad in ("cell_id,seed\n", "\x00\x01 not a table", None):
        extra = folder / "early_geometry.csv"
        extra.unlink()
        if bad is None:
            os.mkfifo(extra)  # would block a plain read
        else:
            extra.write_text(bad)
        assert main(["evaluate", "rules", str(folder), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "early_geometry.csv" in err and "Traceback" not in err
        assert not out.exists()


def test_what_is_not_a_results_folder_or_an_analysis_is_refused(tmp_path, capsys):
    out = tmp_path / "x.md"
    assert main(["evaluate", "race", str(tmp_path / "missing"), "--out", str(out)]) == 2
    assert "no such results folder" in capsys.readouterr().err
    assert main(["evaluate", "race", str(RESULTS / "clahe-2048"), "--first", "1"]) == 2
    assert "--first 1" in capsys.readouterr().err
    (tmp_path / "notes").mkdir()
    assert main(["evaluate", "tpe", str(tmp_path / "notes")]) == 2
    assert "results.csv" in capsys.readouterr().err
    assert not out.exists()


def test_a_folder_without_its_sweep_file_is_a_subject_of_its_own(tmp_path, capsys):
    """grid.json is enough to analyse a folder; without sweep.yaml the subject is unknown, and
    leaving one subject out holds that folder out alone."""
    folder = tmp_path / "clahe-copy"
    shutil.copytree(RESULTS / "clahe-2048", folder)
    (folder / "sweep.yaml").unlink()
    out = tmp_path / "rules.md"
    assert main(["-q", "evaluate", "rules", str(folder), str(RESULTS / "transfer-2048"), "--out", str(out)]) == 0
    folds = json.loads(out.with_suffix(".json").read_text())["leave_one_out"]["subject"]["folds"]
    assert sorted(f["fold"] for f in folds) == ["clahe-copy (no sweep.yaml: subject unknown)", "dragonfly"]


def test_agreement_refuses_a_grid_for_a_summary(capsys):
    """A results folder's grid.json also lists axes; it is not an analysis."""
    assert main(["evaluate", "agreement", str(RESULTS / "clahe-2048" / "grid.json")]) == 2
    assert "not a summary.json written by `harness analyze`" in capsys.readouterr().err
