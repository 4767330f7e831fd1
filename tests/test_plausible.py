"""Class 8 of the reliability issue: `harness measure` refuses to give a plausible wrong answer.

A model measured against another scene's render, a reference length the scene does not have, a
model whose images or cameras are not the render's, or whose sweep recorded another render:
exit 2 with the reason, instead of a 35 % error with empty notes."""

import json
import shutil

import pytest

from harness.cli import main
from harness.render.capture import make_capture
from harness.subjects.cuboid import CuboidOptions


@pytest.fixture(scope="module")
def two_scenes(cache_layout, tiny_capture):
    a = make_capture(cache_layout, CuboidOptions(size_mm=(60.0, 40.0, 30.0)), tiny_capture, seed=0).path
    b = make_capture(cache_layout, CuboidOptions(size_mm=(30.0, 30.0, 30.0)), tiny_capture, seed=0).path
    return a, b


def measure(capsys, *args):
    code = main(["measure", *map(str, args), "--json"])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_a_model_of_another_scene_is_refused(two_scenes, capsys):
    a, b = two_scenes
    code, out, err = measure(capsys, a / "gt_model", "--scene", b)
    assert code == 2 and out == ""
    assert "does not look like a reconstruction of" in err and "% of the diagonal" in err and "--force" in err
    code, out, _ = measure(capsys, a / "gt_model", "--scene", b, "--force")
    assert code == 0 and json.loads(out)["mean_abs_pct_error"] > 10  # measured, as asked


def test_the_right_model_still_measures_exactly(two_scenes, capsys):
    a, _ = two_scenes
    code, out, _ = measure(capsys, a / "gt_model", "--scene", a)
    assert code == 0 and json.loads(out)["mean_abs_pct_error"] < 1e-6


def test_an_unknown_reference_is_refused(two_scenes, capsys):
    a, _ = two_scenes
    code, out, err = measure(capsys, a / "gt_model", "--scene", a, "--reference", "q9")
    assert code == 2 and out == ""
    assert "--reference 'q9': not a reference length of this cuboid; accepted: x1, x2, y1, y2, z1, z2" in err
    code, out, _ = measure(capsys, a / "gt_model", "--scene", a, "--reference", "z2")
    assert code == 0 and json.loads(out)["reference_length"] == "z2"


def test_a_sweeps_record_of_another_render_is_refused(two_scenes, tmp_path, capsys):
    a, b = two_scenes
    cell = tmp_path / "cells" / "0000-abc"
    shutil.copytree(a / "gt_model", cell / "sparse" / "0")
    (cell / "provenance.json").write_text(json.dumps({"capture_key": a.name, "render_dir": str(a)}))
    code, _, err = measure(capsys, cell / "sparse" / "0", "--scene", b, "--force")
    assert code == 2 and f"it was reconstructed from render folder {a}" in err
    code, _, _ = measure(capsys, cell / "sparse" / "0", "--scene", a)
    assert code == 0


def test_foreign_images_or_a_larger_camera_are_refused(two_scenes, tmp_path, capsys):
    import pycolmap

    a, _ = two_scenes
    rec = pycolmap.Reconstruction(str(a / "gt_model"))
    image = next(iter(rec.images.values()))
    image.name = "IMG_4711.JPG"
    (tmp_path / "renamed").mkdir()
    rec.write(str(tmp_path / "renamed"))
    code, _, err = measure(capsys, tmp_path / "renamed", "--scene", a)
    assert code == 2 and "are not views of this render (e.g. IMG_4711.JPG)" in err

    rec = pycolmap.Reconstruction(str(a / "gt_model"))
    cam = next(iter(rec.cameras.values()))
    cam.width, cam.height = cam.width * 2, cam.height * 2
    (tmp_path / "larger").mkdir()
    rec.write(str(tmp_path / "larger"))
    code, _, err = measure(capsys, tmp_path / "larger", "--scene", a)
    assert code == 2 and "its camera is 400 x 300 px; the render is 200 x 150" in err
