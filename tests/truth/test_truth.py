"""Ground truth from calibrated cameras: every pose and baseline metric on known answers, the
truth model's reading and writing, and Middlebury's par files."""

import math

import numpy as np
import pycolmap
import pytest

from harness.errors import ConfigError
from harness.geometry import look_at
from harness.truth.accuracy import (
    align_centres,
    baseline_pairs,
    baseline_pct_errors,
    measure_poses,
    pose_auc,
    pose_errors,
    relative_pose_errors,
    ring_centre,
)
from harness.truth.cameras import (
    TruthCameras,
    import_middlebury,
    read_middlebury,
    read_truth,
    scaled_camera,
    write_truth_model,
)


def ring(n=8, radius=0.5, height=0.2):
    """``n`` cameras on a ring around the origin looking at it: (R, t, C) in metres."""
    Rs, ts, Cs = [], [], []
    for k in range(n):
        a = 2 * math.pi * k / n
        eye = np.array([radius * math.cos(a), radius * math.sin(a), height])
        R, t = look_at(eye, np.zeros(3))
        Rs.append(R)
        ts.append(t)
        Cs.append(eye)
    return np.stack(Rs), np.stack(ts), np.stack(Cs)


def rot_z(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_x(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def test_look_at_centres_are_where_the_cameras_are():
    R, t, C = ring()
    np.testing.assert_allclose(-np.einsum("nji,nj->ni", R, t), C, atol=1e-12)


def test_an_exact_model_reads_zero_and_a_similar_one_too():
    R, t, C = ring()
    sim, used = align_centres(C, C)
    assert sim.s == pytest.approx(1.0) and used.all()
    rot, cen = pose_errors(R, C, R, C, sim)
    assert np.abs(rot).max() < 1e-5 and np.abs(cen).max() < 1e-9
    # The same cameras in another frame: X' = s Q X + d, so R' = R Q^T, C' = s Q C + d.
    s, Q, d = 0.37, rot_z(40) @ rot_x(25), np.array([3.0, -1.0, 2.0])
    R2, C2 = np.einsum("nij,kj->nik", R, Q), s * C @ Q.T + d
    sim, _ = align_centres(C2, C)
    assert sim.s == pytest.approx(1 / s)
    rot, cen = pose_errors(R2, C2, R, C, sim)
    assert np.abs(rot).max() < 1e-5 and np.abs(cen).max() < 1e-9


def test_one_camera_moved_5_mm_reads_5_mm_with_the_robust_alignment():
    R, t, C = ring(n=12, radius=500.0, height=200.0)  # millimetres
    moved = C.copy()
    moved[3] += np.array([3.0, 4.0, 0.0])  # 5 mm
    sim, used = align_centres(moved, C, "robust")
    rot, cen = pose_errors(R, moved, R, C, sim)
    assert not used[3] and used.sum() == 11
    assert cen[3] == pytest.approx(5.0, abs=1e-6) and np.delete(cen, 3).max() < 1e-6
    # Least squares spreads the 5 mm over every camera.
    sim, _ = align_centres(moved, C)
    _, cen = pose_errors(R, moved, R, C, sim)
    assert 3.5 < cen[3] < 5.0 and np.delete(cen, 3).mean() > 0.3


def test_least_squares_is_pycolmaps_sim3d_where_it_answers_and_works_on_a_flat_ring():
    R, t, C = ring(n=6, height=0.2)
    C[::2, 2] += 0.05  # off the plane: pycolmap's estimator answers
    Q, d = rot_z(20) @ rot_x(10), np.array([0.1, 0.2, 0.3])
    src = 2.5 * C @ Q.T + d
    ours, _ = align_centres(src, C)
    theirs = pycolmap.estimate_sim3d(src, C)
    assert ours.s == pytest.approx(theirs.scale) and np.allclose(ours.R, theirs.rotation.matrix(), atol=1e-9)
    flat = ring(n=6, height=0.0)[2]
    assert pycolmap.estimate_sim3d(flat, flat) is None  # why harness does not call it
    sim, _ = align_centres(flat * 3.0, flat)
    assert sim.s == pytest.approx(1 / 3) and np.allclose(sim.R, np.eye(3), atol=1e-9)
    with pytest.raises(ValueError, match="in a line"):
        align_centres(np.outer(np.arange(4.0), [1, 0, 0]), np.outer(np.arange(4.0), [1, 0, 0]))


def test_a_known_rotation_error_reads_that_angle():
    R, t, C = ring()
    wrong = R.copy()
    wrong[2] = rot_x(3.0) @ R[2]  # camera 2 turned 3 degrees about its own x axis
    sim, _ = align_centres(C, C)
    rot, _ = pose_errors(wrong, C, R, C, sim)
    assert rot[2] == pytest.approx(3.0, abs=1e-9) and np.delete(rot, 2).max() < 1e-5


def test_relative_pose_errors_are_frame_free_and_see_a_turned_camera():
    R, t, C = ring(n=4)
    Q = rot_z(70)
    R2, C2 = np.einsum("nij,kj->nik", R, Q), 2.0 * C @ Q.T
    t2 = -np.einsum("nij,nj->ni", R2, C2)
    assert np.abs(relative_pose_errors(R2, t2, R, t)).max() < 1e-5  # another frame and scale: exact
    R3 = R.copy()
    R3[0] = rot_x(2.0) @ R[0]
    t3 = -np.einsum("nij,nj->ni", R3, C)
    err = relative_pose_errors(R3, t3, R, t)
    assert len(err) == 6  # pairs (0,1) (0,2) (0,3) (1,2) (1,3) (2,3)
    assert np.all(err[:3] >= 2.0 - 1e-9) and np.abs(err[3:]).max() < 1e-5


def test_pose_auc_hand_worked():
    # errors 0.5, 1.5, 3: recall steps to 1/3, 2/3, 1. Up to 1 degree: the curve is 0 to 0.5,
    # then 1/3 to 1: area 0.5 * (1/3) / 2 + 0.5 * 1/3 = 0.25, over 1.
    # Up to 2: 0.25 (to 1) - 0.5*1/3 + area to 1.5 = 0.0833 + 1/3 = 0.4167, then 0.5 * 2/3 = 0.3333:
    # (0.08333 + 0.16667 + 0.5 * (1/3 + 2/3)... computed below exactly by trapezoids of the step curve.
    aucs = pose_auc([3.0, 0.5, 1.5], (1.0, 2.0, 5.0))
    assert aucs[0] == pytest.approx(0.25)
    # To 2: trapezoids (0,0)-(0.5,1/3): 1/12; (0.5,1/3)-(1.5,2/3): 1/2; (1.5,2/3)-(2,2/3): 1/3: sum 11/12, / 2.
    assert aucs[1] == pytest.approx(11 / 24)
    # To 5: 1/12 + 1/2 + (1.5 * (2/3 + 1) / 2 = 5/4) + 2 * 1 = 23/6... over 5.
    assert aucs[2] == pytest.approx((1 / 12 + 1 / 2 + 5 / 4 + 2.0) / 5)
    assert pose_auc([0.0, 0.0], (1.0,)) == [pytest.approx(1.0)] and math.isnan(pose_auc([], (1.0,))[0])


def test_the_ring_centre_is_where_the_cameras_look():
    R, t, C = ring(n=6)
    np.testing.assert_allclose(ring_centre(R, C + [1.0, 2.0, 3.0]), [1.0, 2.0, 3.0], atol=1e-9)
    with pytest.raises(ValueError, match="parallel"):
        ring_centre(np.stack([np.eye(3)] * 3), np.eye(3))


def test_baselines_are_the_pairs_90_degrees_apart_and_read_eq_6():
    R, t, C = ring(n=8, height=0.0)  # 45 degrees apart, in the plane of the centre
    pairs = baseline_pairs(C, np.zeros(3))
    assert pairs == [(i, j) for i in range(8) for j in range(i + 1, 8) if 2 <= (j - i) <= 6]
    assert np.abs(baseline_pct_errors(C, C, pairs, 1.0)).max() < 1e-12
    # A model 1 % too large reads -1 % on every baseline (known minus measured).
    np.testing.assert_allclose(baseline_pct_errors(C, C, pairs, 1.01), -1.0)
    stretched = C * [1.02, 1.0, 1.0]  # 2 % long along x: the baseline from 0 to 4 (along x) reads -2 %
    pct = baseline_pct_errors(stretched, C, [(0, 4), (2, 6)], 1.0)
    assert pct == pytest.approx([-2.0, 0.0], abs=1e-12)


def _model_from(R, t, names, camera=("PINHOLE", 640, 480, (800.0, 800.0, 320.0, 240.0))):
    rec = pycolmap.Reconstruction()
    rec.add_camera_with_trivial_rig(pycolmap.Camera(model=camera[0], width=camera[1], height=camera[2],
                                                    params=list(camera[3]), camera_id=1))
    for k, name in enumerate(names, start=1):
        rec.add_image_with_trivial_frame(pycolmap.Image(name=name, camera_id=1, image_id=k),
                                         pycolmap.Rigid3d(pycolmap.Rotation3d(R[k - 1]), t[k - 1]))
    return rec


def test_measure_poses_on_a_model_in_another_frame_reads_zero_and_counts_baselines():
    R, t, C = ring(n=8, height=0.0)
    truth = TruthCameras(tuple(f"p{k}.png" for k in range(8)), R, t, (("PINHOLE", 640, 480, (800.0,) * 4),) * 8, 1000.0)
    Q = rot_z(33)
    R2, C2 = np.einsum("nij,kj->nik", R, Q), 4.0 * C @ Q.T + 1.0
    t2 = -np.einsum("nij,nj->ni", R2, C2)
    views = [f"view_{k:03d}.png" for k in range(8)]
    rec = _model_from(R2[:7], t2[:7], views[:7])  # one photograph not registered
    row = measure_poses(rec, truth, {v: f"p{k}.png" for k, v in enumerate(views)})
    assert row["pose_alignment_cameras"] == 7 and row["baselines"] == 15  # the 22 pairs, less the 7 of p7
    for col in ("pose_rotation_error_max_deg", "pose_centre_error_max_mm", "baselines_mean_abs_pct_error"):
        assert abs(row[col]) < 1e-6, col
    assert row["pose_auc_1deg"] == pytest.approx(1.0, abs=1e-6)
    # Camera 1 moved 5 mm (0.005 m) along its ring tangent: the robust alignment reads 5 mm.
    C3 = C.copy()
    C3[1] += 0.005 * np.array([-math.sin(math.pi / 4), math.cos(math.pi / 4), 0.0])
    rec = _model_from(R, -np.einsum("nij,nj->ni", R, C3), views)
    row = measure_poses(rec, truth, {v: f"p{k}.png" for k, v in enumerate(views)}, "robust")
    assert row["pose_centre_error_max_mm"] == pytest.approx(5.0, abs=1e-6)
    assert row["pose_centre_error_median_mm"] < 1e-6 and row["pose_alignment_cameras"] == 7
    empty = measure_poses(_model_from(R[:2], t[:2], views[:2]), truth, {v: f"p{k}.png" for k, v in enumerate(views)})
    assert math.isnan(empty["pose_centre_error_median_mm"]) and empty["baselines"] == 0


def test_a_truth_model_round_trips_text_and_needs_no_points(tmp_path):
    R, t, C = ring(n=5)
    cams = [("PINHOLE", 640, 480, (800.0, 801.0, 320.5, 240.5))] * 5
    write_truth_model(tmp_path / "m", [f"a{k}.png" for k in range(5)], R, t, cams)
    (tmp_path / "m" / "points3D.txt").unlink()
    truth = read_truth(tmp_path / "m", "m")
    assert truth.names == tuple(f"a{k}.png" for k in range(5)) and truth.mm_per_unit == 1000.0
    np.testing.assert_allclose(truth.centres, C, atol=1e-9)
    assert truth.cameras[0] == ("PINHOLE", 640, 480, (800.0, 801.0, 320.5, 240.5))
    with pytest.raises(ConfigError, match="expected one of m, cm, mm"):
        read_truth(tmp_path / "m", "inch")
    with pytest.raises(ConfigError, match="not a COLMAP model"):
        read_truth(tmp_path, "m")


PAR = """3
a.png 800 0 319.5 0 801 239.5 0 0 1 {R0} {t0}
b.png 800 0 319.5 0 801 239.5 0 0 1 {R1} {t1}
c.png 800 0 319.5 0 801 239.5 0 0 1 {R2} {t2}
"""


def test_a_middlebury_par_file_imports_with_centres_minus_r_transpose_t(tmp_path):
    R, t, C = ring(n=3)
    text = PAR.format(**{f"R{k}": " ".join(f"{v:.17g}" for v in R[k].ravel()) for k in range(3)},
                      **{f"t{k}": " ".join(f"{v:.17g}" for v in t[k]) for k in range(3)})
    (tmp_path / "x_par.txt").write_text(text)
    names, K, Rr, tr = read_middlebury(tmp_path / "x_par.txt")
    assert names == ["a.png", "b.png", "c.png"] and K[0][0, 2] == 319.5
    import_middlebury(tmp_path / "x_par.txt", tmp_path / "truth", (640, 480))
    truth = read_truth(tmp_path / "truth", "m")
    np.testing.assert_allclose(truth.centres, -np.einsum("nji,nj->ni", Rr, tr), atol=1e-9)
    np.testing.assert_allclose(truth.centres, C, atol=1e-9)
    # Middlebury's pixel centres are integers; COLMAP's pixel corner is the origin: +0.5.
    assert truth.cameras[0] == ("PINHOLE", 640, 480, (800.0, 801.0, 320.0, 240.0))
    (tmp_path / "bad_par.txt").write_text("2\na.png 1 2 3\n")
    with pytest.raises(ConfigError, match="says 2 images, lists 1"):
        read_middlebury(tmp_path / "bad_par.txt")
    (tmp_path / "bad_par.txt").write_text(text.replace(" 0 0 1 ", " 0 0 2 ", 1))
    with pytest.raises(ConfigError, match="line 2: K is not"):
        read_middlebury(tmp_path / "bad_par.txt")


def test_a_true_camera_scales_with_resized_photographs():
    cam = ("PINHOLE", 640, 480, (800.0, 801.0, 320.0, 240.0))
    model, params = scaled_camera(cam, 448, 336)
    assert model == "PINHOLE" and [float(v) for v in params.split(",")] == pytest.approx([560.0, 560.7, 224.0, 168.0])
    assert scaled_camera(("SIMPLE_RADIAL", 640, 480, (800.0, 320.0, 240.0, 0.1)), 320, 240)[1].endswith(",0.1")
    with pytest.raises(ValueError, match="another shape"):
        scaled_camera(cam, 640, 640)


def test_cloud_accuracy_and_completeness_hand_worked():
    from harness.geometry import Similarity
    from harness.truth.accuracy import cloud_accuracy, cloud_completeness, measure_cloud

    scan = np.array([[0.0, 0, 0], [10, 0, 0], [20, 0, 0], [30, 0, 0]])
    # Points 0.5, 1.5 and 3 mm off the scan: median accuracy 1.5.
    points = np.array([[0.0, 0.5, 0], [10, 1.5, 0], [20, 0, 3]])
    assert cloud_accuracy(points, scan) == pytest.approx(1.5)
    # Scan points with a point within 1 mm: the first only (1 of 4); within 2: three; the fourth never.
    assert cloud_completeness(points, scan, 1.0) == pytest.approx(25.0)
    assert cloud_completeness(points, scan, 2.0) == pytest.approx(50.0)
    assert cloud_completeness(points, scan, 5.0) == pytest.approx(75.0)
    assert cloud_accuracy(scan, scan) == 0.0 and cloud_completeness(scan, scan, 0.1) == 100.0
    # Through the alignment and the units: a model at half scale, in metres.
    half = Similarity(2.0, np.eye(3), np.zeros(3))
    row = measure_cloud(scan / 2 / 1000, half, scan / 1000, 1000.0)
    assert row["cloud_accuracy_median_mm"] == pytest.approx(0.0, abs=1e-9)
    assert row["cloud_completeness_pct_1mm"] == 100.0 and row["cloud_points"] == 4
    assert math.isnan(cloud_accuracy(np.zeros((0, 3)), scan))
    # The background far from the scan (a turntable 100 mm away) is cropped, and counted.
    row = measure_cloud(np.vstack([scan, [[15.0, 100.0, 0.0]]]), Similarity(1.0, np.eye(3), np.zeros(3)), scan, 1.0)
    assert row["cloud_points"] == 4 and row["cloud_points_all"] == 5 and row["cloud_accuracy_median_mm"] == 0.0


def test_colmaps_own_comparison_sits_beside_the_harness_and_agrees():
    """pycolmap.compare_reconstructions on the same model: an exact model in another frame reads
    zero; a camera moved 5 mm reads 5 mm at its maximum (the others inliers of the alignment);
    a camera turned 2 degrees reads 2 degrees, as the harness's own columns do. The ring has a
    height (a real ring is never exactly flat): on an exactly flat one COLMAP's alignment of
    camera centres fails, and its columns are NaN with 0 images compared."""
    from harness.truth.accuracy import colmap_comparison

    R, t, C = ring(n=8, height=0.2)
    names = tuple(f"p{k}.png" for k in range(8))
    truth = TruthCameras(names, R, t, (("PINHOLE", 640, 480, (800.0,) * 4),) * 8, 1000.0)
    views = [f"view_{k:03d}.png" for k in range(8)]
    rename = {v: n for v, n in zip(views, names)}
    Q = rot_z(33)
    R2, C2 = np.einsum("nij,kj->nik", R, Q), 4.0 * C @ Q.T + 1.0
    row = measure_poses(_model_from(R2, -np.einsum("nij,nj->ni", R2, C2), views), truth, rename)
    assert row["colmap_images_compared"] == 8
    assert row["colmap_rotation_error_max_deg"] < 1e-6 and row["colmap_centre_error_max_mm"] < 1e-6
    C3 = C.copy()
    C3[1] += 0.005 * np.array([-math.sin(math.pi / 4), math.cos(math.pi / 4), 0.0])
    row = measure_poses(_model_from(R, -np.einsum("nij,nj->ni", R, C3), views), truth, rename)
    # COLMAP refits its similarity by least squares on the inliers (all 8 within 5 % of the
    # radius), as the harness's least_squares alignment does: the same numbers, the moved
    # camera's error shared out by the fit (3.75 mm of the 5, the others read the rest).
    assert row["colmap_centre_error_max_mm"] == pytest.approx(row["pose_centre_error_max_mm"], abs=1e-6)
    assert row["colmap_centre_error_median_mm"] == pytest.approx(row["pose_centre_error_median_mm"], abs=1e-6)
    assert 3.0 < row["colmap_centre_error_max_mm"] < 5.0
    R4 = R.copy()
    R4[2] = rot_x(2.0) @ R[2]  # camera 2 turned 2 degrees about its own x, centre kept
    row = colmap_comparison(_model_from(R4, -np.einsum("nij,nj->ni", R4, C), views), truth, rename)
    assert row["colmap_rotation_error_max_deg"] == pytest.approx(2.0, abs=1e-6)
    assert row["colmap_centre_error_max_mm"] < 1e-6
    assert colmap_comparison(_model_from(R[:1], t[:1], views[:1]), truth, rename)["colmap_images_compared"] == 0

    Rf, tf, _ = ring(n=8, height=0.0)
    flat = TruthCameras(names, Rf, tf, truth.cameras, 1000.0)
    assert colmap_comparison(_model_from(Rf, tf, views), flat, rename)["colmap_images_compared"] == 0
