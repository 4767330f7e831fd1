"""The first images' geometry (harness.pipeline.early_geometry): hand-worked coverage and ray
angles, an exact synthetic model reading zero, and a synthetic dataset's triangulation angle
recovered through the database and the three-view mini-reconstruction."""

import math

import numpy as np
import pytest

from harness.pipeline.early_geometry import first_images_geometry, grid_coverage, max_ray_angle_deg, model_geometry


def test_grid_coverage_counts_occupied_cells():
    # a 2 x 2 grid over 100 x 50: cells are 50 x 25
    xy = [(10, 10), (12, 11), (60, 10), (10, 30), (100, 10), (-1, 5)]  # two in one cell; x = 100 and x < 0 outside
    assert grid_coverage(xy, 100, 50, grid=(2, 2)) == pytest.approx(75.0)
    assert grid_coverage(np.zeros((0, 2)), 100, 50) == 0.0
    everywhere = [(x + 0.5, y + 0.5) for x in range(8) for y in range(6)]
    assert grid_coverage(everywhere, 8, 6) == 100.0  # the default 8 x 6 grid
    with pytest.raises(ValueError):
        grid_coverage(xy, 0, 50)


def test_max_ray_angle_is_the_widest_pair():
    assert max_ray_angle_deg((0, 0, 0), [(1, 0, 0), (0, 2, 0)]) == pytest.approx(90.0)
    # three centres: 45 degrees between the first two, 90 between the first and the third
    assert max_ray_angle_deg((0, 0, 0), [(1, 0, 0), (1, 1, 0), (0, 0, 5)]) == pytest.approx(90.0)
    assert max_ray_angle_deg((1, 1, 1), [(2, 1, 1), (0, 1, 1)]) == pytest.approx(180.0)
    assert math.isnan(max_ray_angle_deg((0, 0, 0), [(1, 0, 0)]))


def _angles_by_hand(rec):
    out = []
    for p in rec.points3D.values():
        c = [rec.images[e.image_id].projection_center() for e in p.track.elements]
        best = 0.0
        for i in range(len(c)):
            for j in range(i + 1, len(c)):
                u, v = c[i] - p.xyz, c[j] - p.xyz
                best = max(best, math.degrees(math.acos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))))
        out.append(best)
    return float(np.median(out))


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """Three exact views of 200 points, their keypoints, matches and verified geometry in a
    COLMAP database (pycolmap's synthetic dataset, no outliers, no noise)."""
    import pycolmap

    folder = tmp_path_factory.mktemp("synthetic")
    o = pycolmap.SyntheticDatasetOptions()
    o.num_rigs, o.num_cameras_per_rig, o.num_frames_per_rig, o.num_points3D = 1, 1, 3, 200
    o.num_points2D_without_point3D = 0
    o.camera_model_id, o.camera_params = pycolmap.CameraModelId.SIMPLE_PINHOLE, [1280.0, 512.0, 384.0]
    pycolmap.set_random_seed(1)
    db = pycolmap.Database.open(str(folder / "database.db"))
    truth = pycolmap.synthesize_dataset(o, db)
    db.close()
    return truth, folder / "database.db"


def test_exact_model_reads_zero_and_its_tracks(synthetic):
    truth, _ = synthetic
    g = model_geometry(truth)
    assert g["first3_mini_registered"] == 3 and g["first3_mini_points"] == 200
    assert g["first3_mini_reproj_px"] == pytest.approx(0.0, abs=1e-9)
    assert g["first3_mini_track_length"] == pytest.approx(np.mean([p.track.length() for p in truth.points3D.values()]))
    assert g["first3_tri_angle_deg"] == pytest.approx(_angles_by_hand(truth), abs=1e-9)
    assert model_geometry(None)["first3_mini_registered"] == 0
    assert math.isnan(model_geometry(None)["first3_tri_angle_deg"])


def test_database_path_recovers_the_truth(synthetic):
    """Through the database: the mini-reconstruction finds the true triangulation angle (angles
    do not depend on the gauge) at a reprojection error near zero, and the coverage is that of
    the true observations."""
    truth, database = synthetic
    g = first_images_geometry(database)
    assert g["first3_mini_registered"] == 3 and g["first3_mini_points"] == 200
    assert g["first3_mini_reproj_px"] < 1e-3
    assert g["first3_tri_angle_deg"] == pytest.approx(_angles_by_hand(truth), abs=1e-3)
    cams = {c: truth.cameras[c] for c in truth.cameras}
    expected = np.mean([grid_coverage([p.xy for p in im.points2D], cams[im.camera_id].width, cams[im.camera_id].height)
                        for im in truth.images.values()])
    assert g["first3_coverage_pct"] == pytest.approx(expected)


def test_the_cells_options_are_left_alone(synthetic):
    import pycolmap

    _, database = synthetic
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads, options.random_seed = 1, 3
    first_images_geometry(database, options)
    assert list(options.image_names) == [] and options.extract_colors and options.random_seed == 3
