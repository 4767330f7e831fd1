"""Known-answer tests of the whole measurement on a tiny real render and its exact model."""

import math

import cv2
import numpy as np
import pycolmap
import pytest
from conftest import part_ids

from harness.geometry import Camera, project
from harness.pipeline.measure import Truth, measure_reconstruction
from harness.render.capture import make_capture, render_views
from harness.render.folder import load_positions, load_truth

PART_IDS = part_ids("cuboid")

LENGTHS = ("x1", "x2", "y2", "z1", "z2")


@pytest.fixture()
def gt_model(tiny_render):
    return pycolmap.Reconstruction(str(tiny_render.path / "gt_model"))


@pytest.fixture(scope="module")
def truth(tiny_render):
    return Truth(tiny_render.path)


def test_render_folder_is_complete(tiny_render, tiny_capture):
    folder = tiny_render.path
    n = tiny_capture.n_views
    assert n == 12
    for sub in ("images", "labels"):
        assert len(list((folder / sub).glob("*.png"))) == n
    assert len(list((folder / "positions").glob("*.npz"))) == n
    gt = load_truth(folder)
    assert [v["angle_deg"] for v in gt["views"]] == [30.0 * i for i in range(12)]
    img = cv2.imread(str(folder / "images" / "view_000.png"))
    assert img.shape == (150, 200, 3) and img.std() > 10


def test_positions_reproject_to_their_pixels(tiny_render):
    gt = load_truth(tiny_render.path)
    cam = Camera(**gt["camera"])
    for view in gt["views"][:3]:
        pos = load_positions(tiny_render.path, view["name"], cam)
        labels = cv2.imread(str(tiny_render.path / "labels" / view["name"]), cv2.IMREAD_UNCHANGED)
        rows, cols = np.nonzero((labels >= 1) & (labels <= 6))
        uv, _ = project(cam, np.array(view["R"]), np.array(view["t"]), pos[rows, cols].astype(float))
        err = np.abs(uv - np.c_[cols + 0.5, rows + 0.5])
        assert err.max() < 0.01


def test_labels_cover_faces_and_turntable(tiny_render):
    labels = cv2.imread(str(tiny_render.path / "labels" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    counts = np.bincount(labels.ravel(), minlength=8)
    assert counts[PART_IDS["-y"]] > 100 and counts[PART_IDS["top"]] > 50
    assert counts[PART_IDS["turntable"]] > 100 and counts[PART_IDS["backdrop"]] > 100
    assert counts[PART_IDS["+y"]] == 0  # the far face is hidden at angle 0


def test_ground_truth_model_measures_zero_error(gt_model, truth):
    row = measure_reconstruction(gt_model, truth)
    for name in LENGTHS:
        assert abs(row[f"pct_error_{name}"]) < 0.05, name
    assert row["mean_abs_pct_error"] < 0.05
    assert row["median_point_error_pct_diag"] < 0.01
    assert row["mean_rotation_error_deg"] < 1e-3
    assert row["mean_centre_error_mm"] < 0.01


def test_stretch_along_x_is_recovered(gt_model, truth):
    for p in gt_model.points3D.values():
        p.xyz = p.xyz * np.array([1.02, 1.0, 1.0])
    row = measure_reconstruction(gt_model, truth)
    assert row["pct_error_x1"] == pytest.approx(-2.0, abs=0.05)
    assert row["pct_error_x2"] == pytest.approx(-2.0, abs=0.05)
    for name in ("y2", "z1", "z2"):
        assert abs(row[f"pct_error_{name}"]) < 0.05, name


@pytest.mark.parametrize("scale, axis_angle, shift", [
    (0.013, [0.3, -1.2, 0.4], [5.0, -2.0, 7.0]),
    (250.0, [2.0, 0.1, -0.5], [-100.0, 30.0, 0.0]),
])
def test_similarity_transform_changes_nothing(gt_model, truth, scale, axis_angle, shift):
    before = measure_reconstruction(gt_model, truth)
    gt_model.transform(pycolmap.Sim3d(scale, pycolmap.Rotation3d(np.array(axis_angle)), np.array(shift)))
    after = measure_reconstruction(gt_model, truth)
    for key, value in before.items():
        if isinstance(value, float) and math.isfinite(value):
            if key.startswith("pct_error") or key == "mean_abs_pct_error":
                assert abs(after[key] - value) <= 0.01, key
            else:
                assert after[key] == pytest.approx(value, rel=1e-4, abs=1e-4), key  # deg, mm, %


def test_renders_are_reused_across_angle_steps_and_seeds(cache_layout, tiny_scene, tiny_capture, tiny_render):
    from dataclasses import replace

    coarser = replace(tiny_capture, angle_step=60.0)
    _, rendered, _ = render_views(cache_layout, tiny_scene, coarser)
    assert rendered == 0
    other_seed = make_capture(cache_layout, tiny_scene, replace(tiny_capture, noise=0.02), seed=1)
    assert other_seed.rendered == 0 and other_seed.path != tiny_render.path
    again = make_capture(cache_layout, tiny_scene, tiny_capture, seed=0)
    assert again.path == tiny_render.path and again.rendered == 0


@pytest.mark.slow
def test_sensor_noise_depends_on_seed(cache_layout, tiny_scene, tiny_capture):
    from dataclasses import replace

    noisy = replace(tiny_capture, noise=0.02)
    a = make_capture(cache_layout, tiny_scene, noisy, seed=1)
    b = make_capture(cache_layout, tiny_scene, noisy, seed=2)
    ia = cv2.imread(str(a.path / "images" / "view_000.png")).astype(int)
    ib = cv2.imread(str(b.path / "images" / "view_000.png")).astype(int)
    assert np.abs(ia - ib).mean() > 1.0


@pytest.mark.slow
def test_radial_distortion_ground_truth_stays_exact(cache_layout, tiny_scene, tiny_capture):
    from dataclasses import replace

    cap = make_capture(cache_layout, tiny_scene, replace(tiny_capture, k1=-0.1), seed=0)
    assert cap.rendered == 0  # distortion is applied to the cached pinhole render
    rec = pycolmap.Reconstruction(str(cap.path / "gt_model"))
    assert rec.cameras[1].params[3] == pytest.approx(-0.1)
    row = measure_reconstruction(rec, Truth(cap.path))
    assert row["mean_abs_pct_error"] < 0.05


@pytest.mark.slow
def test_defocus_blurs_and_exposure_brightens(cache_layout, tiny_scene, tiny_capture):
    from dataclasses import replace

    def sharpness_and_mean(capture):
        cap = make_capture(cache_layout, tiny_scene, capture, seed=0)
        img = cv2.imread(str(cap.path / "images" / "view_000.png"), cv2.IMREAD_GRAYSCALE)
        return cv2.Laplacian(img.astype(np.float64), cv2.CV_64F).var(), img.mean()

    base = replace(tiny_capture, angle_step=180.0, spp=32)
    sharp, mean = sharpness_and_mean(base)
    blurred, _ = sharpness_and_mean(replace(base, aperture_mm=6.0, focus_mm=120.0))
    _, bright = sharpness_and_mean(replace(base, exposure=2.0))
    assert blurred < 0.5 * sharp
    assert bright > mean + 10


def test_coarser_angle_step_views_are_the_finer_steps_photographs(cache_layout, tiny_scene, tiny_capture, tiny_render):
    """Sensor noise follows the turntable angle, so a 60-degree set is the 30-degree set's even
    views, byte for byte: features and matches are shared between angle-step cells."""
    from dataclasses import replace

    coarse = make_capture(cache_layout, tiny_scene, replace(tiny_capture, angle_step=60.0), seed=0)
    for k in range(6):
        a = (coarse.path / "images" / f"view_{k:03d}.png").read_bytes()
        b = (tiny_render.path / "images" / f"view_{2 * k:03d}.png").read_bytes()
        assert a == b, k
