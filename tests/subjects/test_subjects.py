"""Subjects as plugins: the registry, each subject's own validation, scene presets, and a third
subject written outside harness (examples/stepped_block.py) run end to end by its dotted path."""

import ast
import os
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pycolmap
import pytest

from harness.cli import main
from harness.errors import ConfigError
from harness.subjects import SubjectError, get_subject, subject_for
from harness.subjects.base import Subject, class_problems
from harness.subjects.cuboid import Cuboid
from harness.subjects.dragonfly import Dragonfly
from harness.sweep.parser import load_sweep, parse_sweep
from harness.sweep.presets import find_preset

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def problems(doc, **kw):
    with pytest.raises(ConfigError) as exc:
        parse_sweep(doc, **kw)
    return exc.value.problems


# --------------------------------------------------------------------------------------------
# The registry


def test_builtins_and_dotted_paths_resolve_to_classes():
    assert get_subject("cuboid") is Cuboid and get_subject("dragonfly") is Dragonfly
    assert get_subject("harness.subjects.cuboid:Cuboid") is Cuboid  # module:Class
    assert get_subject("harness.subjects.dragonfly") is Dragonfly  # the module's one subject


@pytest.mark.parametrize("name, fragment", [
    ("sphere", "unknown subject 'sphere'; accepted: 'cuboid', 'dragonfly', 'mesh', 'photos', or a dotted path"),
    ("no_such_lab.vase", "cannot import 'no_such_lab.vase': No module named 'no_such_lab' (is its folder on PYTHONPATH?)"),
    ("harness.metrics", "defines 0 Subject subclasses"),
    ("harness.subjects.cuboid:Nope", "has no 'Nope'"),
    ("harness.subjects.cuboid:CuboidOptions", "is not a subclass of harness.subjects.Subject"),
    ("os.path; rm -rf", "unknown subject"),
])
def test_a_name_that_is_no_subject_says_why(name, fragment):
    with pytest.raises(SubjectError, match=None) as exc:
        get_subject(name)
    assert fragment in str(exc.value)


def test_a_lab_module_that_fails_as_it_is_imported_is_a_message(tmp_path, monkeypatch):
    (tmp_path / "broken_lab.py").write_text("raise RuntimeError('calibration file missing')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    found = problems({"name": "s", "scene": {"type": "broken_lab:Vase"}})
    assert "scene.type: importing 'broken_lab' failed: RuntimeError: calibration file missing" in found[0]


def test_an_incomplete_subject_class_is_refused_with_what_it_lacks():
    class Half(Subject):
        parts = ("body", "turntable")
        references = ("length",)

        def shapes(self, ctx):
            return {}

    found = " ".join(class_problems(Half))
    assert "use one of the rig's" in found  # 'turntable' is the rig's part
    assert "does not implement turntable_radius_mm()" in found and "does not implement measure()" in found
    assert "does not implement shapes()" not in found


def test_shape_ids_map_to_the_longest_part_prefix():
    class Two(Dragonfly):
        parts = ("wing", "wing_tip")

    assert Two.part_of_shape("wing_tip_l") == "wing_tip" and Two.part_of_shape("wing_fore") == "wing"
    assert Two.part_of_shape("wingless") is None and Two.part_of_shape("wing") == "wing"


def test_no_subject_branch_outside_the_subjects_package():
    """Nothing outside harness/subjects/ compares against a subject's name."""
    names = {"cuboid", "dragonfly"}
    offenders = []
    for path in sorted((ROOT / "harness").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare):
                consts = [c.value for c in ast.walk(node) if isinstance(c, ast.Constant)]
                if names & set(map(str, consts)):
                    offenders.append(f"{path.name}:{node.lineno}")
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[-1] in names:
                offenders.append(f"{path.name}:{node.lineno} imports {node.module}")
    assert offenders == []


# --------------------------------------------------------------------------------------------
# Each subject validates its own options


def test_a_cuboid_refuses_a_dragonfly_option_and_says_whose_it_is():
    found = problems({"name": "s", "scene": {"type": "cuboid", "wing_opacity": [0.1, 0.5]}})
    assert len(found) == 1
    assert "scene.wing_opacity: unknown key 'wing_opacity' (wing_opacity is an option of the dragonfly, " \
           "not of this cuboid)" in found[0]


def test_a_dragonfly_refuses_the_cuboids_size():
    found = problems({"name": "s", "scene": {"type": "dragonfly", "size_mm": [60, 40, 30]}})
    assert "scene.size_mm: unknown key 'size_mm' (size_mm is an option of the cuboid" in found[0]


def test_the_subject_cannot_be_swept_and_must_exist():
    assert "cannot be swept" in problems({"name": "s", "scene": {"type": ["cuboid", "dragonfly"]}})[0]
    assert "scene.type: unknown subject 'cylinder'" in problems({"name": "s", "scene": {"type": "cylinder"}})[0]
    assert "scene.type" in problems({"name": "s", "scene": {"type": {"a": 1}}})[0]


def test_the_reference_must_be_one_of_the_subjects_lengths():
    assert "'outer' is not a reference length of the cuboid" in problems(
        {"name": "s", "scene": {"type": "cuboid"}, "measurement": {"reference": "outer"}})[0]
    assert "'y1' is not a reference length of the dragonfly; accepted: 'outer'" in problems(
        {"name": "s", "scene": {"type": "dragonfly"}, "measurement": {"reference": "y1"}})[0]
    sweep = parse_sweep({"name": "s", "scene": {"type": "cuboid"}, "measurement": {"reference": ["x1", "z2"]}})
    assert [c.config.measurement.reference for c in sweep.cells] == ["x1", "z2"]


def test_a_dragonfly_sweep_no_longer_carries_cuboid_options_into_its_render_key():
    from harness.options import CaptureOptions
    from harness.render.capture import render_key

    a = parse_sweep({"name": "s", "scene": {"type": "dragonfly"}}).cells[0].config.scene
    assert not hasattr(a, "size_mm") and not hasattr(a, "albedo")
    c = parse_sweep({"name": "s", "scene": {"type": "cuboid"}}).cells[0].config.scene
    assert not hasattr(c, "wing_opacity")
    assert render_key(a, CaptureOptions()) != render_key(c, CaptureOptions())


# --------------------------------------------------------------------------------------------
# Scene presets


def test_a_preset_is_the_same_scene_as_its_options_inline():
    inline = load_sweep(ROOT / "sweeps" / "quick.yaml", ["scene={type: cuboid, size_mm: [60, 40, 30]}"])
    preset = load_sweep(ROOT / "sweeps" / "quick.yaml")
    assert [c.config for c in preset.cells] == [c.config for c in inline.cells]
    assert preset.document["scene"]["type"] == "cuboid" and "preset" not in preset.document["scene"]


def test_a_preset_with_overrides_and_an_axis(tmp_path):
    sweep = tmp_path / "s.yaml"
    sweep.write_text("name: s\nscene: {preset: scenes/dragonfly-paper.yaml, body_contrast: [0.5, 1.0]}\n")
    cells = load_sweep(sweep).cells
    assert [c.config.scene.body_contrast for c in cells] == [0.5, 1.0]
    assert {c.config.scene.wing_opacity for c in cells} == {0.25}
    # --set reaches into a scene given as a preset's path
    sweep.write_text("name: s\nscene: dragonfly-paper\n")
    assert load_sweep(sweep, ["scene.wing_opacity=0.4"]).cells[0].config.scene.wing_opacity == 0.4


def test_a_preset_beside_the_sweep_file_comes_first_and_its_problems_name_it(tmp_path):
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "cuboid-paper.yaml").write_text("type: cuboid\nsize_mm: [10, 10, 10]\nalbdo: 0.5\n")
    sweep = tmp_path / "s.yaml"
    sweep.write_text("name: s\nscene: scenes/cuboid-paper.yaml\n")
    with pytest.raises(ConfigError) as exc:
        load_sweep(sweep)
    (problem,) = exc.value.problems
    assert "scene.albdo: unknown key 'albdo'" in problem and f"(set in {tmp_path / 'scenes' / 'cuboid-paper.yaml'})" in problem
    (tmp_path / "scenes" / "cuboid-paper.yaml").write_text("type: cuboid\nsize_mm: [10, 10, 10]\n")
    assert load_sweep(sweep).cells[0].config.scene.size_mm == (10.0, 10.0, 10.0)


@pytest.mark.parametrize("scene, text, fragment", [
    ("nowhere.yaml", None, "'nowhere.yaml': no such scene file"),
    ("p.yaml", "type: cuboid\npreset: q.yaml\n", "cannot name another preset"),
    ("p.yaml", "- 1\n- 2\n", "expected a mapping of a subject's options"),
    ("p.yaml", "type: cuboid\ntype: dragonfly\n", "duplicate key 'type'"),
    ("p.yaml", "a: !!python/object/apply:os.system ['true']\n", "not valid YAML"),
])
def test_a_bad_preset_is_refused(tmp_path, scene, text, fragment):
    if text is not None:
        (tmp_path / scene).write_text(text)
    sweep = tmp_path / "s.yaml"
    sweep.write_text(f"name: s\nscene: {scene}\n")
    with pytest.raises(ConfigError) as exc:
        load_sweep(sweep)
    assert fragment in " ".join(exc.value.problems)


def test_a_preset_error_is_exit_2_with_the_shipped_presets_listed(tmp_path, capsys):
    sweep = tmp_path / "s.yaml"
    sweep.write_text("name: s\nscene: {preset: cuboid-papr}\n")
    assert main(["sweep", str(sweep), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "shipped presets: ball-bar, cuboid-paper, cylinder, dino-sparse-ring, dragonfly-paper, stepped-block" in err and "Traceback" not in err


def test_every_shipped_sweep_uses_a_preset():
    import yaml

    for path in sorted((ROOT / "sweeps").glob("*.yaml")):
        scene = yaml.safe_load(path.read_text())["scene"]
        for entry in scene if isinstance(scene, list) else [scene]:
            ref = entry if isinstance(entry, str) else entry.get("preset")
            assert ref and find_preset(ref, None) is not None, (path.name, entry)


# --------------------------------------------------------------------------------------------
# A subject of the lab's own, outside harness


@pytest.fixture
def lab_module(monkeypatch):
    """examples/ importable here and in every child process, as a lab's PYTHONPATH would be."""
    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(EXAMPLES), os.environ.get("PYTHONPATH", "")]))
    yield "stepped_block:SteppedBlock"
    sys.modules.pop("stepped_block", None)
    get_subject.cache_clear()


def test_the_lab_subject_validates_its_own_options(lab_module):
    assert "scene.step_mm: 40 must be under height_mm (30)" in problems(
        {"name": "s", "scene": {"type": lab_module, "step_mm": 40}})[0]
    assert "scene.albedo: unknown key 'albedo' (albedo is an option of the cuboid and the mesh, not of this stepped block)" in \
        problems({"name": "s", "scene": {"type": lab_module, "albedo": 0.5}})[0]


@pytest.mark.slow
def test_the_lab_subjects_ground_truth_measures_zero_and_a_moved_step_exactly(lab_module, cache_layout):
    """Known answers through the generic label pass: the exact model reads 0 %; the step's
    points moved up by 0.3 mm read the hand-worked errors."""
    from harness.options import CaptureOptions
    from harness.pipeline.measure import Truth, label_points, measure_reconstruction
    from harness.render.capture import make_capture

    scene = get_subject(lab_module).Options(type=lab_module)
    capture = CaptureOptions(angle_step=30.0, resolution=(200, 150), spp=1, noise=0.0, full_well=0.0)
    folder = make_capture(cache_layout, scene, capture, seed=0).path
    # The folder names the lab's module; it is measured only against the class the user names.
    rec, truth = pycolmap.Reconstruction(str(folder / "gt_model")), Truth(folder, subject=get_subject(lab_module))
    row = measure_reconstruction(rec, truth)
    assert row["reference_length"] == "height" and row["points_top"] > 50 and row["points_step"] > 50
    assert abs(row["pct_error_step"]) < 1e-6 and abs(row["pct_error_riser"]) < 1e-6
    points = label_points(rec, truth)
    for pid in points.ids[points.part == points.part_ids["step"]]:
        rec.points3D[pid].xyz = rec.points3D[pid].xyz + np.array([0.0, 0.0, 0.3])
    row = measure_reconstruction(rec, truth)
    assert row["pct_error_step"] == pytest.approx(-0.3 / 15 * 100, abs=1e-6)  # measured 15.3 mm
    assert row["pct_error_riser"] == pytest.approx(0.3 / 15 * 100, abs=1e-6)  # measured 14.7 mm
    assert row["mean_abs_pct_error"] == pytest.approx(2.0, abs=1e-6)


@pytest.mark.slow
def test_a_lab_subject_runs_a_sweep_end_to_end_by_its_dotted_path(lab_module, tmp_path):
    sweep = tmp_path / "block.yaml"
    sweep.write_text(textwrap.dedent(f"""
        name: block
        scene: {{type: "{lab_module}", texture_contrast: 0.8}}
        capture: {{angle_step: 15, distance_mm: 170, resolution: [320, 240], spp: 2, noise: 0.005}}
        preprocess:
          - {{op: clahe, clip_limit: [1.0, 2.0]}}
        seeds: [0]
    """))
    out = tmp_path / "out"
    # Two jobs: the cells run in child processes, which import the lab's module themselves.
    assert main(["sweep", str(sweep), "--out", str(out), "--cache", str(tmp_path / "cache"), "--jobs", "2",
                 "--no-progress"]) == 0
    df = pd.read_csv(out / "results.csv")
    assert list(df["status"]) == ["ok", "ok"], df["failure_reason"].tolist()
    assert (df["registered"] == 24).all() and (df["reference_length"] == "height").all()
    for col in ("pct_error_step", "pct_error_riser"):
        assert df[col].abs().max() < 3.0, df[col].tolist()  # a few tenths of a percent is typical
    assert df["median_point_error_pct_diag"].max() < 1.0
    saved = load_sweep(out / "sweep.yaml")  # the results folder's sweep stands on its own
    assert saved.cells[0].config.scene == load_sweep(sweep).cells[0].config.scene
    assert main(["analyze", str(out)]) == 0
    assert subject_for(saved.cells[0].config.scene).name == "stepped block"
