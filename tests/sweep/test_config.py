import subprocess
import sys
import textwrap

import pytest

from harness.errors import ConfigError
from harness.sweep.parser import load_sweep, parse_sweep

BASE = {"name": "t", "scene": {"type": "cuboid"}, "capture": {"angle_step": 9}}


def problems(doc):
    with pytest.raises(ConfigError) as info:
        parse_sweep(doc, source="s.yaml")
    return info.value.problems


def with_(**kw):
    doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    doc.update(kw)
    return doc


def test_defaults_and_views():
    sweep = parse_sweep(BASE)
    (cell,) = sweep.cells
    assert cell.config.capture.n_views == 40
    assert cell.config.capture.resolution == (2048, 1536)
    assert cell.config.seed == 0


def test_n_views_is_floor_of_revolution():
    for step, n in [(7.2, 50), (7, 51), (90, 4), (100, 3), (180, 2)]:
        sweep = parse_sweep(with_(capture={"angle_step": step}))
        assert sweep.cells[0].config.capture.n_views == n


def test_grid_is_cartesian_product_with_seeds_fastest():
    doc = with_(capture={"angle_step": [9, 18], "noise": [0.0, 0.01, 0.02]},
                preprocess=[{"op": "clahe", "clip_limit": [1.0, 2.0]}], seeds=[0, 1])
    sweep = parse_sweep(doc)
    assert len(sweep.cells) == 2 * 3 * 2 * 2
    first, second = sweep.cells[0].config, sweep.cells[1].config
    assert (first.seed, second.seed) == (0, 1)
    assert first.capture == second.capture
    combos = {(c.config.capture.angle_step, c.config.capture.noise, c.config.preprocess[0].kwargs()["clip_limit"])
              for c in sweep.cells}
    assert len(combos) == 12


def test_zip_axes_vary_together():
    doc = with_(capture={"angle_step": [9, 18, 27], "noise": [0.0, 0.01, 0.02]},
                zip=[["capture.angle_step", "capture.noise"]])
    sweep = parse_sweep(doc)
    pairs = [(c.config.capture.angle_step, c.config.capture.noise) for c in sweep.cells]
    assert pairs == [(9, 0.0), (18, 0.01), (27, 0.02)]


def test_zip_of_unequal_lengths_is_rejected():
    doc = with_(capture={"angle_step": [9, 18], "noise": [0.0, 0.01, 0.02]},
                zip=[["capture.angle_step", "capture.noise"]])
    assert any("equal lengths" in p for p in problems(doc))


def test_vector_option_sweeps_as_list_of_vectors():
    doc = with_(capture={"angle_step": 9, "resolution": [[640, 480], [320, 240]]})
    sweep = parse_sweep(doc)
    assert [c.config.capture.resolution for c in sweep.cells] == [(640, 480), (320, 240)]


@pytest.mark.parametrize("doc, path, fragment", [
    (with_(capture={"angle_step": 0}), "capture.angle_step", "(0, 180]"),
    (with_(capture={"angle_step": 181}), "capture.angle_step", "(0, 180]"),
    (with_(capture={"angle_step": "nine"}), "capture.angle_step", "a number"),
    (with_(capture={"angel_step": 9}), "capture.angel_step", "unknown key"),
    (with_(preprocess=[{"op": "gaussian_blur", "kernel": 4}]), "preprocess[0].kernel", "odd"),
    (with_(preprocess=[{"op": "high_pass", "kernel": -3}]), "preprocess[0].kernel", "odd"),
    (with_(preprocess=[{"op": "resize", "factor": 1.5}]), "preprocess[0].factor", "[0.01, 1]"),
    (with_(preprocess=[{"op": "resize", "factor": 0}]), "preprocess[0].factor", "[0.01, 1]"),
    (with_(preprocess=[{"op": "resize"}, {"op": "clahe", "clip_limit": [1.0, -0.5]}]),
     "preprocess[1].clip_limit[1]", "[0, 1000]"),
    (with_(preprocess=[{"op": "sharpen", "kernel": 3}]), "preprocess[0].op", "unknown operation"),
    (with_(preprocess=[{"op": "convolution", "kernel": 2}]), "preprocess[0].kernel", "odd"),
    (with_(reconstruction={"sift": {"peak_treshold": 0.01}}), "reconstruction.sift.peak_treshold",
     "peak_threshold"),
    (with_(reconstruction={"matcher": "vocab"}), "reconstruction.matcher", "sequential"),
    (with_(seeds=[0, 0]), "seeds", "repeats"),
])
def test_bad_values_name_file_path_value_and_accepted(doc, path, fragment):
    found = problems(doc)
    assert any(p.startswith(f"s.yaml: {path}:") and fragment in p for p in found), found


def test_missing_scene_and_all_problems_reported_at_once():
    found = problems({"name": "t", "capture": {"angle_step": -1, "noise": "loud"}})
    assert any(p.startswith("s.yaml: scene:") for p in found)
    assert any("capture.angle_step" in p for p in found)
    assert any("capture.noise" in p for p in found)


def test_resize_missing_factor_is_reported():
    assert any("missing" in p and "factor" in p for p in problems(with_(preprocess=[{"op": "resize"}])))


def test_cli_rejects_bad_file_with_status_2_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(textwrap.dedent("""
        name: bad
        scene: {type: cuboid}
        capture: {angle_step: 200}
        preprocess:
          - {op: clahe, clip_limit: -1}
    """))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "sweep", str(bad), "--out", str(out),
                           "--cache", str(tmp_path / "cache")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "capture.angle_step" in proc.stderr and "preprocess[0].clip_limit" in proc.stderr
    assert not out.exists() and not (tmp_path / "cache").exists()


def test_shipped_sweeps_are_valid():
    from pathlib import Path

    files = sorted(Path(__file__).resolve().parents[2].joinpath("sweeps").glob("*.yaml"))
    assert {f.name for f in files} >= {"quick.yaml", "angle.yaml", "resolution.yaml",
                                       "convolution.yaml", "clahe.yaml"}
    for f in files:
        assert load_sweep(f).cells


def test_config_hash_changes_with_options_only():
    a = parse_sweep(BASE).cells[0]
    b = parse_sweep(BASE).cells[0]
    c = parse_sweep(with_(capture={"angle_step": 10})).cells[0]
    assert a.cell_id == b.cell_id != c.cell_id


def test_command_line_overrides_layer_over_the_file(tmp_path):
    from harness.sweep.overrides import apply_overrides

    doc = {"name": "a", "scene": {"type": "cuboid"}, "capture": {"angle_step": [9, 18]},
           "preprocess": [{"op": "convolution", "kernel": [1, 3]}]}
    out = apply_overrides(doc, ["capture.resolution=[640, 480]", "seeds=[0, 1]", "preprocess[0].kernel=5",
                                "name=a-640", "reconstruction.sift.peak_threshold=0.01"])
    assert out["capture"] == {"angle_step": [9, 18], "resolution": [640, 480]}
    assert out["seeds"] == [0, 1] and out["name"] == "a-640"
    assert out["preprocess"][0] == {"op": "convolution", "kernel": 5}
    assert out["reconstruction"] == {"sift": {"peak_threshold": 0.01}}
    assert doc["capture"] == {"angle_step": [9, 18]}  # the loaded document is untouched
    with pytest.raises(ConfigError) as err:
        apply_overrides(doc, ["capture.resolution", "preprocess[3].kernel=1"])
    assert len(err.value.problems) == 2
    f = tmp_path / "s.yaml"
    f.write_text("name: s\nscene: {type: cuboid}\ncapture: {angle_step: 30}\n")
    from harness.sweep.parser import load_sweep

    sweep = load_sweep(f, ["capture.resolution=[64, 48]", "capture.angle_step=[30, 60]"])
    assert [c.config.capture.resolution for c in sweep.cells] == [(64, 48), (64, 48)]
    with pytest.raises(ConfigError, match="angel_step"):
        load_sweep(f, ["capture.angel_step=9"])  # overrides are validated like the file


def test_an_override_of_a_labelled_axis_drops_the_labels_that_named_the_files_values():
    from harness.sweep.overrides import apply_overrides

    doc = {"name": "t", "preprocess": [{"op": "convolution", "kernel": [1, 3, 3]}, {"op": "resize", "factor": [1.0, 0.7, 0.7]}],
           "zip": [["preprocess[0].kernel", "preprocess[1].factor"]],
           "labels": {"preprocess[0].kernel": ["unfiltered", "sharpen + resize 0.7", "x"]}, "seeds": [0, 1]}
    # A zip partner's new values: the labels named the old ones.
    assert "labels" not in apply_overrides(doc, ["preprocess[1].factor=[1.0, 0.9, 0.9]"])
    assert "labels" not in apply_overrides(doc, ["preprocess[0].kernel=[1, -9, -9]"])
    # The same values again, another key, or new labels given: kept.
    assert apply_overrides(doc, ["preprocess[0].kernel=[1, 3, 3]"])["labels"] == doc["labels"]
    assert apply_overrides(doc, ["seeds=[0]"])["labels"] == doc["labels"]
    new = apply_overrides(doc, ["preprocess[0].kernel=[1, -9, -9]", 'labels={"preprocess[0].kernel": [a, b, c]}'])
    assert new["labels"] == {"preprocess[0].kernel": ["a", "b", "c"]}
    assert doc["labels"]["preprocess[0].kernel"][1] == "sharpen + resize 0.7"  # the file's document untouched
