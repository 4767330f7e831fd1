"""VDI/VDE 2634-2 figures (harness.metrics) on hand-made point sets with known answers."""

import math

import numpy as np
import pytest

from harness.metrics import VDI_EXCLUDE, fit_sphere, flatness, plane_residuals, sphere_probing, sphere_spacing_error


def _rotated(points, seed=0):
    """The same set rigidly moved somewhere else: every figure must be unchanged."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return points @ q.T + np.array([12.0, -7.0, 3.0])


def _grid(n=41, half=20.0):
    g = np.linspace(-half, half, n)
    x, y = np.meshgrid(g, g)
    return np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]


def test_a_perfect_plane_is_perfectly_flat_wherever_it_lies():
    rng, rms = flatness(_rotated(_grid()))
    assert rng == pytest.approx(0, abs=1e-12) and rms == pytest.approx(0, abs=1e-12)


def test_a_centred_plateau_of_height_h_gives_flatness_h():
    pts = _grid()
    bump = (np.abs(pts[:, 0]) <= 5) & (np.abs(pts[:, 1]) <= 5)  # a centred 11 x 11 square of 1681
    pts[bump, 2] = 0.25
    rng, rms = flatness(_rotated(pts, 3), exclude=0.0)
    assert rng == pytest.approx(0.25, abs=1e-12)
    # Residuals: the plane sits at the mean height p h, so the plateau is at (1 - p) h and the rest at -p h.
    p = bump.mean()
    assert rms == pytest.approx(0.25 * math.sqrt(p * (1 - p)), rel=1e-9)


def test_the_standard_leaves_out_three_per_mille_of_points_and_no_more():
    pts = _grid()  # 1681 points: floor(0.003 x 1681) = 5 may go
    pts[:5, 2] = [3.0, -2.0, 1.5, 2.5, -1.0]
    assert flatness(pts)[0] == pytest.approx(0, abs=1e-12)
    pts[5, 2] = 0.5  # a sixth stray point stays in the figure
    assert flatness(pts)[0] == pytest.approx(0.5, rel=1e-3)
    assert int(VDI_EXCLUDE * len(pts)) == 5


def test_plane_residuals_are_signed_distances_to_the_least_squares_plane():
    pts = np.array([[0, 0, 0.1], [1, 0, -0.1], [0, 1, -0.1], [1, 1, 0.1]])  # a shallow saddle: plane z = 0
    r = plane_residuals(pts)
    assert np.abs(r) == pytest.approx(np.full(4, 0.1))
    assert r.sum() == pytest.approx(0)
    with pytest.raises(ValueError):
        plane_residuals(pts[:2])


def _sphere(centre, radius, n=2000, seed=0):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return np.asarray(centre) + radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_a_sphere_is_fitted_exactly_from_a_cap():
    pts = _sphere([5.0, -2.0, 7.0], 12.7)
    cap = pts[pts[:, 2] > 7.0 + 4.0]  # only the top of the ball, as a camera above sees it
    c, r = fit_sphere(cap)
    np.testing.assert_allclose(c, [5.0, -2.0, 7.0], atol=1e-9)
    assert r == pytest.approx(12.7, abs=1e-9)


def test_probing_errors_of_form_and_size():
    pts = _sphere([0, 0, 0], 10.0, n=4000)
    exact = sphere_probing(pts, 20.0)
    assert exact["form"] == pytest.approx(0, abs=1e-9) and exact["size"] == pytest.approx(0, abs=1e-9)
    big = sphere_probing(pts * 1.01, 20.0)
    assert big["size"] == pytest.approx(0.2, abs=1e-9) and big["form"] == pytest.approx(0, abs=1e-9)
    # Alternate points 0.05 in and out: the form error is their spread, the size stays.
    bumpy = pts * (1 + np.where(np.arange(len(pts)) % 2, 0.005, -0.005))[:, None]
    probed = sphere_probing(bumpy, 20.0, exclude=0.0)
    assert probed["form"] == pytest.approx(0.1, abs=0.01)
    assert abs(probed["size"]) < 1e-3


def test_sphere_spacing_error_is_measured_minus_calibrated():
    assert sphere_spacing_error([0, 0, 0], [3.0, 4.0, 0], 5.0) == pytest.approx(0)
    assert sphere_spacing_error([1, 1, 1], [1, 1, 101.5], 100.0) == pytest.approx(0.5)
