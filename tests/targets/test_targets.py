"""Coded targets and scale bars: the file, the geometry, detection, and the measurement's
known answers on exact cameras (no rendering)."""

import math

import numpy as np
import pytest

from harness.errors import ConfigError
from harness.geometry import look_at, rotation_z
from harness.targets.detect import detect_markers
from harness.targets.markers import marker_bitmap, marker_corners, true_bar_lengths, true_corners
from harness.targets.spec import Bar, Marker, Targets, parse_targets
from harness.targets.triangulate import (
    View,
    bar_columns,
    bar_lengths,
    known_bar_lengths,
    triangulate,
    triangulate_corners,
)

RING = {
    "dictionary": "DICT_APRILTAG_36h11",
    "markers": [{"id": i, "size_mm": 10.0, "on": "turntable", "at_mm": [50 * math.cos(i * math.pi / 2),
                                                                        50 * math.sin(i * math.pi / 2)]}
                for i in range(4)],
    "bars": [{"name": "d02", "from": 0, "to": 2}, {"name": "d13", "from": 1, "to": 3},
             {"name": "s01", "from": 0, "to": 1}, {"name": "c0-3", "from": 0, "to": 3, "from_corner": 1}],
    "reference": "d02",
}


def test_a_valid_file_parses_and_reads_back_the_same():
    t = parse_targets(RING)
    assert [m.id for m in t.markers] == [0, 1, 2, 3]
    assert t.bars[3] == Bar("c0-3", 0, 3, None, 1, None)
    assert parse_targets(t.__json__()) == t


def test_yaml_reads_a_bare_on_key_as_true_and_the_parser_takes_it_as_on():
    from harness.userfiles import load_yaml

    doc = load_yaml("dictionary: DICT_4X4_50\nmarkers:\n - {id: 0, size_mm: 8, on: turntable, at_mm: [40, 0]}\n"
                    " - {id: 1, size_mm: 8, on: turntable, at_mm: [-40, 0]}\n"
                    "bars:\n - {name: a, from: 0, to: 1, length_mm: 80}\n - {name: b, from: 1, to: 0, "
                    "length_mm: 80}\nreference: a\n")
    assert True in doc["markers"][0]
    assert parse_targets(doc).markers[0].on == "turntable"


@pytest.mark.parametrize("change, fragment", [
    (lambda d: d.update(dictionary="DICT_QR"), "dictionary: 'DICT_QR' is not accepted"),
    (lambda d: d["markers"][1].update(id=0), "id 0 appears more than once"),
    (lambda d: d["markers"][1].update(id=600), "markers[1].id: 600 is not accepted; expected an integer in [0, 586]"),
    (lambda d: d["markers"][0].update(size_mm=-3), "markers[0].size_mm: -3 is not accepted"),
    (lambda d: d["markers"][0].update(at_mm=[1.0]), "markers[0].at_mm: [1.0] is not accepted; expected a list of 2"),
    (lambda d: d["markers"][0].update(colour="red"), "markers[0].colour: unknown key"),
    (lambda d: d["markers"][0].pop("on"), "markers[0].on: missing; at_mm places a marker"),
    (lambda d: d["markers"][0].update(on="pose"), "markers[0].at_mm: [50.0, 0.0] is not accepted; expected a list of 3"),
    (lambda d: d["bars"][0].update(to=9), "bars[0].to: 9 is not one of the markers' ids"),
    (lambda d: d["bars"][0].update(to=0), "bars[0]: joins marker 0 to itself"),
    (lambda d: d["bars"][1].update(name="d02"), "name 'd02' appears more than once"),
    (lambda d: d["bars"][1].update(from_corner=4), "bars[1].from_corner: 4 is not accepted"),
    (lambda d: d["bars"][1].update(length_mm=0), "bars[1].length_mm: 0 is not accepted"),
    (lambda d: d.update(bars=d["bars"][:1]), "at least two bars"),
    (lambda d: d.update(reference="nope"), "reference: 'nope' is not one of the bars"),
])
def test_a_bad_file_names_the_key_path(change, fragment):
    import copy

    doc = copy.deepcopy(RING)
    change(doc)
    with pytest.raises(ConfigError) as exc:
        parse_targets(doc, "t.yaml")
    assert any(fragment in p for p in exc.value.problems), exc.value.problems
    assert all(p.startswith("t.yaml") for p in exc.value.problems)


def test_corners_of_a_turned_marker_on_the_disc_by_hand():
    from harness.targets.spec import LIFT_MM

    m = Marker(0, 10.0, "turntable", (30.0, 0.0), 90.0)
    c = marker_corners(m, {})
    # Turned 90 degrees: the image's right is +y, its up -x. Top-left = centre - right + up.
    expected = np.array([[30 - 5, -5, 0], [30 - 5, 5, 0], [30 + 5, 5, 0], [30 + 5, -5, 0]]) + [0, 0, LIFT_MM]
    assert np.allclose(c, expected)


def test_a_marker_on_a_face_lies_on_it_and_faces_out():
    from harness.subjects.cuboid import Cuboid

    cub = Cuboid(Cuboid.Options(size_mm=(60.0, 40.0, 30.0)))
    faces = cub.flat_faces()
    c = marker_corners(Marker(1, 8.0, "+x", (5.0, 2.0)), faces)
    assert np.allclose(c[:, 0], 30.0 + 0.02)  # on the +x face, lifted
    # Seen from outside (+x), the image reads left to right along the face's u (+y here).
    assert c[1, 1] - c[0, 1] == pytest.approx(8.0) and np.allclose(c.mean(0)[1:], [5.0, 15.0 + 2.0])


def test_detection_finds_the_drawn_corners_to_a_tenth_of_a_pixel():
    img = np.full((300, 400), 255, np.uint8)
    px = 12
    bitmap = marker_bitmap("DICT_APRILTAG_36h11", 7, px)  # 10 cells with the quiet zone
    img[50:50 + bitmap.shape[0], 100:100 + bitmap.shape[1]] = bitmap
    found = detect_markers(img, "DICT_APRILTAG_36h11")
    assert list(found) == [7]
    # The outer black square starts one cell in; pixel edges are at integers, as COLMAP's.
    x0, y0, side = 100 + px, 50 + px, 8 * px
    expected = np.array([[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]], float)
    assert np.abs(found[7] - expected).max() < 0.1


def test_edge_lines_find_the_corners_of_a_foreshortened_marker_better_than_corner_refinement():
    """A marker seen at a slant (a homography), drawn at 8x and area-averaged down, as a
    camera's pixels average a scene: the edge-line corners are within 0.1 px of the truth."""
    import cv2

    from harness.targets.detect import refine_corners

    k, px = 8, 10
    bitmap = marker_bitmap("DICT_APRILTAG_36h11", 3, px)  # 100 x 100 with the quiet zone
    src = np.array([[px, px], [9 * px, px], [9 * px, 9 * px], [px, 9 * px]], float)  # outer black square
    dst = np.array([[60.3, 40.7], [131.9, 52.2], [124.6, 88.1], [52.8, 70.4]])  # slanted, sub-pixel
    # Coordinates with pixel edges at integers (COLMAP's, what detect_markers returns); OpenCV's
    # warp puts pixel centres at integers, hence the half-pixel shifts.
    H = cv2.getPerspectiveTransform((src - 0.5).astype(np.float32), (dst * k - 0.5).astype(np.float32))
    big = cv2.warpPerspective(bitmap, H, (200 * k, 140 * k), flags=cv2.INTER_NEAREST, borderValue=255)
    img = cv2.resize(big, (200, 140), interpolation=cv2.INTER_AREA)
    truth = dst
    found = detect_markers(img, "DICT_APRILTAG_36h11")
    assert list(found) == [3]
    assert np.abs(found[3] - truth).max() < 0.1, found[3] - truth
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, _, _ = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11),
                                            params).detectMarkers(img)
    subpix = corners[0].reshape(4, 2) + 0.5
    assert np.abs(found[3] - truth).mean() < np.abs(subpix - truth).mean()
    square = np.array([[10.0, 10.0], [40.0, 10.0], [40.0, 40.0], [10.0, 40.0]])
    flat = np.full((50, 50), 128, np.uint8)  # no edges to fit: the corners come back as given
    assert np.array_equal(refine_corners(flat, square, 8), square)


# --------------------------------------------------------------------------------------------
# Known answers on exact cameras


def _ring_views(n=16, k1=0.02):
    import pycolmap

    cam = pycolmap.Camera(model="SIMPLE_RADIAL", width=800, height=600, params=[900.0, 400.0, 300.0, k1])
    views = []
    for i in range(n):
        e = math.radians(30)
        eye = rotation_z(-360 * i / n) @ (np.array([0, -math.cos(e), math.sin(e)]) * 260)
        R, t = look_at(eye, np.array([0.0, 0.0, 0.0]))
        views.append(View(f"v{i:02d}.png", cam, R, t))
    return views


def _observe(views, corners):
    """Exact detections: each corner's true projection in every view where it is in front."""
    found = {}
    for v in views:
        marks = {}
        for mid, c in corners.items():
            xc = c @ v.R.T + v.t
            marks[mid] = np.asarray(v.camera.img_from_cam(xc))
        found[v.name] = (marks, (v.camera.width, v.camera.height))
    return found


def _measure(targets, views, found, known=None):
    points = triangulate_corners(views, found, targets, gate_px=2.0)
    measured, reasons = bar_lengths(targets, points)
    truth = true_bar_lengths(targets, true_corners(targets, {}))
    return bar_columns(targets, measured, known or known_bar_lengths(targets, truth), reasons), points


def test_exact_cameras_measure_every_bar_to_a_hundredth_of_a_percent():
    targets = parse_targets(RING)
    views = _ring_views()
    row, points = _measure(targets, views, _observe(views, true_corners(targets, {})))
    for b in targets.bars:
        if b.name != "d02":
            assert abs(row[f"bar_{b.name}_pct_error"]) < 0.01
    assert row["bar_d02_mm"] == pytest.approx(100.0)
    assert row["bar_s01_mm"] == pytest.approx(50 * math.sqrt(2), abs=1e-6)
    truth = true_corners(targets, {})
    assert max(np.linalg.norm(p.xyz - truth[m][k]) for (m, k), p in points.items()) < 1e-6


def test_a_bar_entered_two_percent_too_long_reads_196_percent():
    targets = parse_targets(RING)
    views = _ring_views()
    truth = true_bar_lengths(targets, true_corners(targets, {}))
    known = dict(truth, s01=truth["s01"] * 1.02)
    row, _ = _measure(targets, views, _observe(views, true_corners(targets, {})), known)
    # Eq. 6: (1.02 L - L) / (1.02 L) = 1.96 %
    assert row["bar_s01_pct_error"] == pytest.approx(100 * 0.02 / 1.02, abs=1e-6)
    assert row["bars_mean_abs_pct_error"] == pytest.approx(100 * 0.02 / 1.02 / 3, abs=1e-6)


def test_a_similarity_transform_of_the_model_changes_nothing():
    targets = parse_targets(RING)
    views = _ring_views()
    found = _observe(views, true_corners(targets, {}))
    row, _ = _measure(targets, views, found)
    # The same cameras in a frame scaled by 0.37, turned and moved: x' = s Q x + d.
    s, Q, d = 0.37, rotation_z(33.0) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]]), np.array([5.0, -2.0, 9.0])
    moved = [View(v.name, v.camera, v.R @ Q.T, s * v.t - v.R @ Q.T @ d) for v in views]
    row2, _ = _measure(targets, moved, found)
    for key, value in row.items():
        if key.endswith("_pct_error") or key.endswith("_mm"):
            assert row2[key] == pytest.approx(value, abs=1e-7), key


def test_a_wrong_detection_is_gated_out_and_the_rest_still_measure():
    targets = parse_targets(RING)
    views = _ring_views()
    found = _observe(views, true_corners(targets, {}))
    found["v03.png"][0][1] = found["v03.png"][0][1] + [[15.0, -9.0], [0, 0], [0, 0], [0, 0]]  # one bad corner
    points = triangulate_corners(views, found, targets, gate_px=2.0)
    assert "v03.png" not in points[(1, 0)].views and len(points[(1, 0)].views) == len(views) - 1
    assert points[(1, 0)].rms_px < 1e-6


def test_a_marker_seen_in_one_view_is_nan_with_the_reason():
    targets = parse_targets(RING)
    views = _ring_views()
    found = _observe(views, true_corners(targets, {}))
    for name, (marks, _) in found.items():
        if name != "v00.png":
            marks.pop(3)
    row, points = _measure(targets, views, found)
    assert math.isnan(points[(3, 0)].xyz[0]) and points[(3, 0)].reason == "seen in 1 registered view"
    assert math.isnan(row["bar_d13_pct_error"]) and math.isnan(row["bar_c0-3_pct_error"])
    assert "bar d13: marker 3 corner 0: seen in 1 registered view" in row["bars_notes"]
    assert abs(row["bar_s01_pct_error"]) < 0.01  # the others still measure


def test_triangulation_needs_two_views_apart():
    views = _ring_views()
    X = np.array([1.0, 2.0, 3.0])
    uv = np.array([np.asarray(v.camera.img_from_cam((v.R @ X + v.t)[None]))[0] for v in views[:1]])
    assert triangulate(views[:1], uv).reason == "seen in 1 registered view"
    same = [views[0], View("again", views[0].camera, views[0].R, views[0].t)]
    assert "less than 1 degrees apart" in triangulate(same, np.vstack([uv, uv])).reason


def test_an_unreferenced_reference_bar_makes_every_error_nan():
    t = Targets("DICT_4X4_50", (Marker(0, 5.0), Marker(1, 5.0)), (Bar("a", 0, 1, 10.0), Bar("b", 1, 0, 10.0, 2)), "a")
    row = bar_columns(t, {"a": math.nan, "b": 3.0}, {"a": 10.0, "b": 10.0}, {"a": "never detected"})
    assert math.isnan(row["bar_b_pct_error"]) and "reference bar a unmeasurable" in row["bars_notes"]


# --------------------------------------------------------------------------------------------
# The printed sheet


def test_the_sheet_is_at_true_scale(tmp_path):
    from harness.targets.sheet import print_sheet, sheet_scale_check

    targets = parse_targets(RING)
    pages = print_sheet(targets, tmp_path / "sheet.png", "ring", dpi=300)
    assert pages == 2  # the turntable layout, then the grid
    sides = sheet_scale_check(tmp_path / "sheet.png", targets, 300)
    assert sorted(sides) == [0, 1, 2, 3]
    assert all(abs(s - 10.0) < 0.1 for s in sides.values()), sides  # a 300-dpi pixel is 0.085 mm
    print_sheet(targets, tmp_path / "sheet.pdf", "ring")
    pdf = (tmp_path / "sheet.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page\n") + pdf.count(b"/Type /Page ") >= 2
    assert b"595.2" in pdf and b"841.8" in pdf  # A4 in points


def test_targets_commands_check_and_refuse(tmp_path, capsys):
    import yaml

    from harness.cli import main

    good = tmp_path / "ring.yaml"
    good.write_text(yaml.safe_dump(RING))
    assert main(["targets", "check", str(good)]) == 0
    assert "4 markers, 4 bars (reference d02)" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(dict(RING, reference="zz")))
    assert main(["targets", "print", str(bad), "--out", str(tmp_path / "x.pdf")]) == 2
    assert "reference: 'zz' is not one of the bars" in capsys.readouterr().err
    assert not (tmp_path / "x.pdf").exists()
    assert main(["targets", "print", str(good), "--out", str(tmp_path / "x.svg")]) == 2


@pytest.mark.slow
def test_a_marker_printed_on_a_face_renders_where_its_truth_says():
    from harness.geometry import project
    from harness.options import CaptureOptions
    from harness.render.rig import Renderer, camera_pose, intrinsics
    from harness.render.sensor import sensor
    from harness.subjects.cuboid import Cuboid

    targets = parse_targets({"dictionary": "DICT_APRILTAG_36h11",
                             "markers": [{"id": 5, "size_mm": 16.0, "on": "-y", "at_mm": [4.0, 0.0], "rotation_deg": 20},
                                         {"id": 6, "size_mm": 12.0, "on": "top", "at_mm": [-12.0, 4.0]}],
                             "bars": [{"name": "a", "from": 5, "to": 6}, {"name": "b", "from": 6, "to": 5, "to_corner": 0}],
                             "reference": "a"})
    subject = Cuboid(Cuboid.Options(size_mm=(60.0, 40.0, 30.0), targets=targets))
    capture = CaptureOptions(resolution=(640, 480), spp=4, noise=0.0, full_well=0.0, elevation_deg=45.0)
    renderer = Renderer(subject, capture)
    try:
        rgb, position, labels = renderer.render(0.0)
    finally:
        renderer.close()
    image = sensor(rgb, capture, np.random.default_rng(0))[..., ::-1]
    found = detect_markers(image, targets.dictionary)
    R, t = camera_pose(subject, capture, 0.0)
    corners = true_corners(targets, subject.flat_faces())
    assert sorted(found) == [5, 6]
    for mid in (5, 6):
        uv = project(intrinsics(capture), R, t, corners[mid])[0]
        assert np.abs(found[mid] - uv).max() < 0.6, (mid, found[mid], uv)
    ids = subject.part_ids()
    u, v = np.rint(project(intrinsics(capture), R, t, corners[5].mean(0)[None])[0][0]).astype(int)
    assert labels[v, u] == ids["-y"]  # a marker on a face is labelled as that face


def test_triangulation_is_the_same_on_every_run_and_keeps_the_agreeing_views():
    """pycolmap's LO-RANSAC draws are seeded: the same corner, to the bit, on every run; a
    wrong detection is left out of the views kept."""
    import sys as _sys
    from pathlib import Path as _Path

    _sys.path.insert(0, str(_Path(__file__).resolve().parents[2] / "benchmarks"))
    from triangulation import observations, ring

    from harness.targets.triangulate import triangulate

    views = ring(12)
    X = np.array([5.0, 3.0, 10.0])
    uv = observations(views, X, 2, np.random.default_rng(1))
    first = triangulate(views, uv, 2.0)
    for _ in range(3):
        again = triangulate(views, uv, 2.0)
        assert np.array_equal(again.xyz, first.xyz) and again.views == first.views
    assert len(first.views) == 10 and "v000" not in first.views and "v001" not in first.views
    assert np.linalg.norm(first.xyz - X) < 0.05
