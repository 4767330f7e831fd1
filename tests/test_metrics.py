"""Metric functions on small hand-worked numbers."""

import math

import numpy as np
import pytest

from harness.geometry import (
    Camera,
    distort,
    look_at,
    project,
    robust_similarity,
    rotation_angle_deg,
    rotation_z,
    umeyama,
    undistort,
)
from harness.metrics import fit_plane, intersect_planes, mean_abs, percent_error, scaled_percent_errors
from harness.pipeline.sfm_stats import match_percentages, summarise_pairs, track_length_histogram
from harness.subjects.cuboid import cuboid_lengths


def test_percent_error_eq6():
    assert percent_error(40.0, 39.0) == pytest.approx(2.5)
    assert percent_error(60.0, 61.2) == pytest.approx(-2.0)
    assert percent_error(30.0, 30.0) == 0.0


def test_scaled_percent_errors_normalise_to_reference():
    known = {"x1": 60.0, "y1": 40.0, "z1": 30.0}
    # Model in arbitrary units, half scale, x 1 % long, z 2 % short.
    measured = {"x1": 30.3, "y1": 20.0, "z1": 14.7}
    e = scaled_percent_errors(measured, known, "y1")
    assert set(e) == {"x1", "z1"}
    assert e["x1"] == pytest.approx(-1.0)
    assert e["z1"] == pytest.approx(2.0)
    assert mean_abs(e.values()) == pytest.approx(1.5)


def test_scaled_errors_nan_when_reference_missing():
    e = scaled_percent_errors({"x1": 1.0, "y1": math.nan}, {"x1": 60.0, "y1": 40.0}, "y1")
    assert math.isnan(e["x1"])
    assert math.isnan(mean_abs([math.nan]))


def test_match_percentages_hand_numbers():
    assert match_percentages(2000, 500, 400) == pytest.approx((25.0, 80.0))
    pm, pi = match_percentages(0, 0, 0)
    assert math.isnan(pm) and math.isnan(pi)


def test_summarise_pairs_first_three():
    s = summarise_pairs([1000, 1200, 1400], [(0, 1, 300, 240), (1, 2, 500, 360)], "first3")
    assert s["first3_features"] == 1200
    assert s["first3_putative"] == 400
    assert s["first3_inliers"] == 300
    assert s["first3_pct_matched"] == pytest.approx(100 * 400 / 1200)
    assert s["first3_pct_inliers"] == pytest.approx(75.0)


def test_track_length_histogram_bins_of_seed_000():
    h = track_length_histogram([2, 2, 3, 4, 6, 7, 11, 12, 40])
    assert h == {"tracks_2": 2, "tracks_3": 1, "tracks_4_6": 2, "tracks_7_11": 2, "tracks_12plus": 2}


def test_fit_plane_exact_and_with_outliers():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-1, 1, (200, 2))
    pts = np.c_[xy, 0.5 * xy[:, 0] - 0.25 * xy[:, 1] + 2.0]  # z = 0.5 x - 0.25 y + 2
    pts[:20, 2] += rng.uniform(1, 3, 20)  # 10 % gross outliers
    n, d, mask = fit_plane(pts)
    n_true = np.array([0.5, -0.25, -1.0])
    scale = np.linalg.norm(n_true)
    assert abs(abs(n @ n_true) / scale - 1) < 1e-9
    assert d / (n @ n_true / scale) == pytest.approx(-2.0 / scale)
    assert not mask[:20].any() and mask[20:].all()


def test_intersect_planes_corner():
    planes = [(np.array([1.0, 0, 0]), 30.0), (np.array([0, 1.0, 0]), 20.0), (np.array([0, 0, 1.0]), 30.0)]
    np.testing.assert_allclose(intersect_planes(planes), [30, 20, 30])
    with pytest.raises(ValueError):
        intersect_planes([planes[0], planes[0], planes[1]])


def test_cuboid_lengths_from_axis_planes():
    X, Y, Z = np.eye(3)
    planes = {"+x": (X, 30.0), "-x": (X, -30.0), "+y": (Y, 20.0), "-y": (-Y, 20.0),
              "top": (Z, 30.0), "bottom": (Z, 0.0)}
    lengths, reasons = cuboid_lengths(planes)
    assert lengths == pytest.approx({"x1": 60, "x2": 60, "y1": 40, "y2": 40, "z1": 30, "z2": 30})
    assert reasons == {}
    del planes["-y"]
    lengths, reasons = cuboid_lengths(planes)
    assert math.isnan(lengths["x2"]) and "-y" in reasons["x2"]
    assert lengths["x1"] == pytest.approx(60)


def test_distortion_round_trip():
    xy = np.array([[0.1, -0.2], [0.3, 0.25], [0.0, 0.0]])
    for k1 in (-0.2, 0.0, 0.15):
        np.testing.assert_allclose(undistort(distort(xy, k1), k1), xy, atol=1e-10)
    # x_d = x (1 + k1 r^2): r^2 = 0.05, k1 = 0.2 -> factor 1.01
    np.testing.assert_allclose(distort(np.array([[0.1, 0.2]]), 0.2), [[0.101, 0.202]])


def test_project_and_look_at():
    R, t = look_at(np.array([0.0, -10.0, 0.0]), np.zeros(3))
    cam = Camera(100, 80, 50.0, 50.0, 40.0)
    uv, z = project(cam, R, t, np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(z, 10.0)
    np.testing.assert_allclose(uv, [[50, 40], [55, 40], [50, 35]])  # x right, z up -> y down


def test_camera_from_fov():
    cam = Camera.from_fov(200, 100, 90.0)
    assert cam.f == pytest.approx(100.0) and (cam.cx, cam.cy) == (100.0, 50.0)


def test_umeyama_recovers_similarity_and_robust_ignores_outliers():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(100, 3))
    R = rotation_z(30.0) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    Y = 2.5 * X @ R.T + np.array([1.0, -2.0, 3.0])
    sim = umeyama(X, Y)
    assert sim.s == pytest.approx(2.5)
    np.testing.assert_allclose(sim.R, R, atol=1e-12)
    Y[:10] += rng.normal(scale=5.0, size=(10, 3))
    sim, mask = robust_similarity(X, Y)
    assert sim.s == pytest.approx(2.5, rel=1e-9)
    assert not mask[:10].any()


def test_rotation_angle():
    assert rotation_angle_deg(np.eye(3)) == pytest.approx(0.0)
    assert rotation_angle_deg(rotation_z(37.0)) == pytest.approx(37.0)
