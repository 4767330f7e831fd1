"""The dragonfly scene: its render and labels, the marker measurement on hand numbers, and
known-answer tests on its exact ground-truth model."""

import math

import cv2
import numpy as np
import pycolmap
import pytest
from conftest import part_ids

from harness.errors import ConfigError
from harness.options import CaptureOptions
from harness.pipeline.measure import Truth, measure_reconstruction
from harness.render.capture import make_capture
from harness.render.folder import load_truth
from harness.subjects.dragonfly import DragonflyOptions, marker_edges, markers
from harness.sweep.parser import parse_sweep

SCENE = DragonflyOptions()
PART_IDS = part_ids("dragonfly")


@pytest.fixture(scope="module")
def render(cache_layout):
    capture = CaptureOptions(angle_step=30.0, resolution=(240, 180), spp=2, noise=0.0, full_well=0.0)
    return make_capture(cache_layout, SCENE, capture, seed=0)


@pytest.fixture()
def gt(render):
    return pycolmap.Reconstruction(str(render.path / "gt_model")), Truth(render.path)


def ring(cx, h, n=5):
    c = np.linspace(-h, h, n)
    pts = {(x, y) for x in c for y in (-h, h)} | {(x, y) for x in (-h, h) for y in c}
    return np.array([[cx + x, y, 5.0] for x, y in sorted(pts)])


def test_marker_edges_on_hand_numbers():
    # Rings of half-size 3 around x = -10 and x = +10: inner rows at -7 and +7 (14 apart),
    # outer rows at -13 and +13 (26 apart).
    a, b = ring(-10.0, 3.0), ring(10.0, 3.0)
    inner, outer, _ = marker_edges(a, b)
    assert inner == pytest.approx(14.0) and outer == pytest.approx(26.0)
    # Points inside a ring (the speckle), a missing dot and one stray beyond a row change nothing.
    inside = [[-9.0, 1.0, 5.0], [-10.5, -0.5, 5.0]]
    stray = [[14.1, 0.2, 5.0]]
    inner, outer, _ = marker_edges(np.vstack([a, inside]), np.vstack([b[1:], stray]))
    assert inner == pytest.approx(14.0) and outer == pytest.approx(26.0)
    # Units and orientation are free: scaled by 0.1 and rotated about z.
    c, s = math.cos(0.7), math.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    inner, outer, _ = marker_edges(0.1 * a @ R.T, 0.1 * b @ R.T)
    assert inner == pytest.approx(1.4) and outer == pytest.approx(2.6)


def test_layout_lengths():
    lay = markers(SCENE)
    h = lay.half_ring
    assert lay.outer_mm == pytest.approx(SCENE.marker_distance_mm + 2 * h)
    assert lay.inner_mm == pytest.approx(SCENE.marker_distance_mm - 2 * h)
    assert 0 < h < SCENE.marker_size_mm / 2


def test_render_looks_like_a_pinned_specimen(render):
    labels = cv2.imread(str(render.path / "labels" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    counts = np.bincount(labels.ravel(), minlength=13)
    for part in ("marker_a", "marker_b", "mount", "body", "wing", "turntable", "backdrop"):
        assert counts[PART_IDS[part]] > 20, part
    image = cv2.imread(str(render.path / "images" / "view_000.png"))
    body = image[labels == PART_IDS["body"]].mean(axis=0)
    back = image[labels == PART_IDS["backdrop"]].mean(axis=0)
    assert body.mean() < back.mean() - 40  # a dark specimen on the white backdrop
    assert body[1] > body[2]  # green, not grey (BGR)
    truth = load_truth(render.path)
    assert set(truth["lengths_mm"]) == {"inner", "outer"}


def test_wings_are_semi_transparent(render):
    """Through a membrane the backdrop shows: wing pixels are brighter than the opaque veins
    and darker than the bare backdrop."""
    labels = cv2.imread(str(render.path / "labels" / "view_003.png"), cv2.IMREAD_UNCHANGED)
    gray = cv2.imread(str(render.path / "images" / "view_003.png"), cv2.IMREAD_GRAYSCALE).astype(float)
    wing = gray[labels == PART_IDS["wing"]]
    assert wing.size > 50
    assert np.percentile(wing, 90) > np.percentile(wing, 10) + 20  # veins vs membrane


def test_ground_truth_model_measures_zero_error(gt):
    rec, truth = gt
    row = measure_reconstruction(rec, truth)
    assert abs(row["pct_error_inner"]) < 0.05
    assert row["length_inner_mm"] == pytest.approx(truth.known_lengths["inner"], abs=0.02)
    assert row["points_marker_a"] >= 6 and row["points_marker_b"] >= 6
    assert row["median_point_error_pct_diag"] < 1e-3


@pytest.mark.parametrize("shift_mm", [0.5, -1.0])
def test_moving_one_marker_gives_the_expected_error(gt, shift_mm):
    rec, truth = gt
    lay = markers(SCENE)
    from harness.pipeline.measure import label_points

    points = label_points(rec, truth)
    b = set(points.ids[points.part == PART_IDS["marker_b"]])
    for pid in b:
        p = rec.points3D[pid]
        p.xyz = p.xyz + np.array([shift_mm, 0.0, 0.0])  # along the marker axis (x)
    row = measure_reconstruction(rec, truth)
    inner, outer = lay.inner_mm, lay.outer_mm
    measured = (inner + shift_mm) * outer / (outer + shift_mm)  # scaled by the moved outer
    expected = (inner - measured) / inner * 100
    assert row["pct_error_inner"] == pytest.approx(expected, abs=0.05)
    assert abs(expected) > 0.3  # the test can fail


@pytest.mark.parametrize("scale, axis_angle, shift", [
    (0.013, [0.3, -1.2, 0.4], [5.0, -2.0, 7.0]),
    (250.0, [2.0, 0.1, -0.5], [-100.0, 30.0, 0.0]),
])
def test_similarity_transform_changes_nothing(gt, scale, axis_angle, shift):
    rec, truth = gt
    before = measure_reconstruction(rec, truth)["pct_error_inner"]
    rec.transform(pycolmap.Sim3d(scale, pycolmap.Rotation3d(np.array(axis_angle)), np.array(shift)))
    assert measure_reconstruction(rec, truth)["pct_error_inner"] == pytest.approx(before, abs=0.01)


def test_marker_size_must_leave_the_inner_edges_apart():
    doc = {"name": "d", "scene": {"type": "dragonfly", "marker_size_mm": 30, "marker_distance_mm": 30}}
    with pytest.raises(ConfigError, match="marker_size_mm"):
        parse_sweep(doc)
    ok = parse_sweep({"name": "d", "scene": {"type": "dragonfly", "body_contrast": [0.3, 1.0]}})
    assert [c.config.scene.body_contrast for c in ok.cells] == [0.3, 1.0]


@pytest.mark.slow
def test_renders_are_reproducible_to_the_bit():
    """Three renders of one view are identical, radiance and positions. With the fore and hind
    wings coplanar where they overlap (VERSION 1), 5 to 54 pixels of a 240 x 180 view differed
    from run to run: the hit there depended on the ray tracer's traversal order."""
    from harness.render.rig import Renderer
    from harness.subjects.dragonfly import Dragonfly

    renderer = Renderer(Dragonfly(SCENE), CaptureOptions(resolution=(240, 180), spp=1))
    try:
        views = [renderer.render(24.0) for _ in range(3)]
    finally:
        renderer.close()
    for rgb, pos, labels in views[1:]:
        assert np.array_equal(rgb, views[0][0]) and np.array_equal(pos, views[0][1])
        assert np.array_equal(labels, views[0][2])
