"""Class 7 of the reliability issue: bad input ends in a one-line message naming the file and
what is wrong (exit 2), a fault of the machine in exit 1, and never a traceback unless --debug."""

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import snapshot

from harness.cli import main

CLAHE = Path(__file__).resolve().parents[2] / "sweeps" / "clahe.yaml"


def fails(capsys, args, code=2):
    got = main(args)
    err = capsys.readouterr().err
    assert got == code, err
    assert "Traceback" not in err and err.strip(), err
    return err


@pytest.fixture
def results_dir(tmp_path):
    from harness.store.layout import claim

    d = claim(tmp_path / "res", "results")
    (d / "sweep.yaml").write_text("name: r\nscene: {type: cuboid}\npreprocess:\n  - {op: clahe, clip_limit: [0, 1]}\n")
    return d


@pytest.mark.parametrize("content, fragment", [
    ("", "not a results table"),
    ("\x00\x01garbage\x02\n\x03", "not a results table"),
    ("a,b\n1,2\n", "no column cell_id"),
    ("cell_id,seed,status,failure_stage,failure_reason\n", "has no rows"),
    ("cell_id,seed,status,failure_stage,failure_reason\n0000-a,0,ok,,\n0000-a,0,ok,,\n", "appear more than once"),
    ("cell_id,seed,status,failure_stage,failure_reason\n0000-a,0,maybe,,\n", "unknown status maybe"),
])
def test_analyze_and_plot_on_a_bad_table(results_dir, capsys, content, fragment):
    (results_dir / "results.csv").write_text(content)
    for command in ("analyze", "plot"):
        err = fails(capsys, [command, str(results_dir)])
        assert str(results_dir / "results.csv") in err and fragment in err, err
    assert not (results_dir / "analysis").exists()


def test_analyze_on_a_folder_that_is_missing_or_not_results(tmp_path, capsys):
    assert "no such results folder" in fails(capsys, ["analyze", str(tmp_path / "nope")])
    assert "results.csv: not found" in fails(capsys, ["analyze", str(tmp_path)])


@pytest.fixture
def photos(tmp_path):
    d = tmp_path / "photos"
    d.mkdir()
    rng = np.random.default_rng(0)
    for i in range(4):
        cv2.imwrite(str(d / f"IMG_{i:04d}.jpg"), rng.integers(0, 255, (60, 80, 3), dtype=np.uint8))
    return d


def test_advise_on_hostile_photograph_folders(photos, tmp_path, capsys):
    out = ["--out", str(tmp_path / "adv")]
    # a file instead of a folder, a missing folder, a folder without images
    assert "is a file; expected a folder of photographs" in fails(
        capsys, ["advise", str(CLAHE), "--images", str(photos / "IMG_0000.jpg"), *out])
    assert "no such folder" in fails(capsys, ["advise", str(CLAHE), "--images", str(tmp_path / "x"), *out])
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no images" in fails(capsys, ["advise", str(empty), *out])
    # a non-image with a .jpg name
    fake = photos / "IMG_0001.jpg"
    saved = fake.read_bytes()
    fake.write_text("this is a text file")
    err = fails(capsys, ["advise", str(photos), *out])
    assert f"{fake}: not a complete image" in err
    # a truncated JPEG (OpenCV would read it half grey and only warn)
    fake.write_bytes(saved[: len(saved) // 2])
    assert f"{fake}: not a complete image" in fails(capsys, ["advise", str(photos), *out])
    fake.write_bytes(saved)
    # photographs of different sizes
    cv2.imwrite(str(photos / "IMG_0002.jpg"), np.zeros((30, 40, 3), np.uint8))
    err = fails(capsys, ["advise", str(photos), *out])
    assert "differ in size" in err and "80 x 60" in err and "40 x 30" in err
    # a single image
    single = tmp_path / "single"
    single.mkdir()
    shutil.copy(photos / "IMG_0000.jpg", single)
    assert "1 image(s); the advisor needs at least 2" in fails(capsys, ["advise", str(single), *out])
    assert not (tmp_path / "adv").exists()


def test_measure_on_missing_empty_and_damaged_models(tiny_render, tmp_path, capsys):
    scene = ["--scene", str(tiny_render.path)]
    assert "no such model folder" in fails(capsys, ["measure", str(tmp_path / "none"), *scene])
    (tmp_path / "empty").mkdir()
    assert "not a COLMAP model (no cameras.bin, images.bin, points3D.bin)" in fails(
        capsys, ["measure", str(tmp_path / "empty"), *scene])
    model = tmp_path / "model"
    shutil.copytree(tiny_render.path / "gt_model", model)
    images = model / "images.bin"
    images.write_bytes(images.read_bytes()[: images.stat().st_size // 2])
    assert f"{model}: not a readable COLMAP model" in fails(capsys, ["measure", str(model), *scene])


def test_measure_against_a_damaged_render_folder(tiny_render, tmp_path, capsys):
    scene = tmp_path / "scene"
    shutil.copytree(tiny_render.path, scene)
    gt = scene / "ground_truth.json"
    gt.write_text(gt.read_text()[:100])
    err = fails(capsys, ["measure", str(tiny_render.path / "gt_model"), "--scene", str(scene)])
    assert f"{scene}: damaged render folder" in err and "ground_truth.json" in err
    (scene / "manifest.json").unlink()  # without its checksums a folder is damaged, not unchecked
    err = fails(capsys, ["measure", str(tiny_render.path / "gt_model"), "--scene", str(scene)])
    assert f"{scene}: damaged render folder" in err and "no manifest.json" in err
    assert "not a render folder (no ground_truth.json)" in fails(
        capsys, ["measure", str(tiny_render.path / "gt_model"), "--scene", str(tmp_path)])


def test_an_internal_error_is_one_line_and_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    import harness.cli as cli

    def broken(args):
        raise KeyError("boom")

    monkeypatch.setitem(cli.COMMANDS, "plot", broken)
    err = fails(capsys, ["plot", str(tmp_path)], code=1)
    assert err.count("\n") == 1 and "internal error: KeyError" in err and "--debug" in err
    with pytest.raises(KeyError):
        main(["--debug", "plot", str(tmp_path)])


def test_an_environment_fault_is_exit_1_with_what_to_do(tmp_path, capsys, monkeypatch):
    import harness.cli as cli
    from harness.errors import EnvironmentFault

    def full(args):
        raise EnvironmentFault("cell 0000-x, stage capture: OSError: [Errno 28] No space left on device")

    monkeypatch.setitem(cli.COMMANDS, "sweep", full)
    before = snapshot(tmp_path)
    err = fails(capsys, ["sweep", "x.yaml"], code=1)
    assert "No space left" in err and "rerun the same command to resume" in err
    assert snapshot(tmp_path) == before
