"""A sweep's `labels:` (a readable name per value of an axis): accepted and carried to the
analysis, and every malformed value refused with its key path before anything is written."""

import json
import textwrap

import pandas as pd
import pytest

from harness.analysis.load import load_results
from harness.cli import main
from harness.errors import ConfigError
from harness.sweep.grid import Grid

SWEEP = textwrap.dedent("""
    name: table1
    scene: {type: cuboid}
    preprocess:
      - {op: convolution, kernel: [1, 3, 3]}
      - {op: resize, factor: [1.0, 0.7, 0.5]}
    zip: [["preprocess[0].kernel", "preprocess[1].factor"]]
""")


@pytest.mark.parametrize("labels, fragment", [
    ('{"preprocess[0].kernel": [a, b]}', "labels.preprocess[0].kernel: expected a list of 3 names, one per value"),
    ('{"preprocess[1].factor": [a, b, c]}', "not the first of its zip group: preprocess[0].kernel"),
    ('{"capture.angle_step": [a, b, c]}', "'capture.angle_step' is not a swept key path"),
    ('{"preprocess[0].kernel": [a, a, b]}', "names must be distinct text"),
    ('{"preprocess[0].kernel": [a, "<b>", c]}', "names must be distinct text"),
    ('{"preprocess[0].kernel": [a, 3, c]}', "names must be distinct text"),
    ("[a, b, c]", "labels: ['a', 'b', 'c'] is not accepted; expected a mapping"),
])
def test_malformed_labels_are_refused_with_their_key_path(tmp_path, capsys, monkeypatch, labels, fragment):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(SWEEP + f"labels: {labels}\n")
    assert main(["sweep", "s.yaml", "--dry-run"]) == 2
    assert fragment in capsys.readouterr().err
    assert not (tmp_path / "results").exists()


def test_labels_reach_the_analysis_and_a_grid_with_bad_labels_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(SWEEP + 'labels: {"preprocess[0].kernel": [none, sharpen, "sharpen + resize"]}\n')
    assert main(["sweep", "s.yaml", "--dry-run"]) == 0
    out = tmp_path / "r"
    out.mkdir()
    (out / "sweep.yaml").write_text((tmp_path / "s.yaml").read_text())
    pd.DataFrame({"cell_id": ["0000-a", "0001-b", "0002-c"], "seed": [0] * 3, "status": ["ok"] * 3,
                  "failure_stage": [""] * 3, "failure_reason": [""] * 3, "preprocess_0_kernel": [1, 3, 3],
                  "preprocess_1_factor": [1.0, 0.7, 0.5]}).to_csv(out / "results.csv", index=False)
    (axis,) = load_results(out).axes
    assert [axis.label(v) for v in axis.values] == ["none", "sharpen", "sharpen + resize"]
    good = {"name": "t", "seeds": [0], "axes": [{"path": "scene", "values": ["a"]}], "zip": []}
    assert Grid.from_json({**good, "labels": {"scene": ["A"]}}, "grid.json").labels == (("scene", ("A",)),)
    for bad in ({"scene": "A"}, {"scene": ["<script>"]}, {"not a path!": ["A"]}, ["A"]):
        with pytest.raises(ConfigError, match="labels are not key paths"):
            Grid.from_json({**good, "labels": bad}, "grid.json")
    assert json.loads(json.dumps(Grid.from_json(good, "g").to_json()))["labels"] == {}
