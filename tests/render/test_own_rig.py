"""A lab's own rig, end to end: targets rendered on the turntable of two subjects in one sweep,
triangulated against truth; the rendered photographs exported to a plain folder and measured
again as a `type: photos` sweep that knows nothing of the render; analyze and advise on both."""

import json
import math

import numpy as np
import pandas as pd
import pytest
import yaml

from harness.cli import main

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]

RING = {"dictionary": "DICT_APRILTAG_36h11",
        "markers": [{"id": i, "size_mm": 14.0, "on": "turntable",
                     "at_mm": [round(38 * math.cos(math.radians(90 * i + 45)), 3),
                               round(38 * math.sin(math.radians(90 * i + 45)), 3)], "rotation_deg": 90 * i}
                    for i in range(4)],
        "bars": [{"name": "d02", "from": 0, "to": 2}, {"name": "d13", "from": 1, "to": 3},
                 {"name": "s01", "from": 0, "to": 1}, {"name": "s23", "from": 2, "to": 3}],
        "reference": "d02"}
CAPTURE = {"angle_step": 15, "resolution": [360, 270], "spp": 2, "distance_mm": 170, "noise": 0.005}


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    root = tmp_path_factory.mktemp("rig")
    (root / "ring.yaml").write_text(yaml.safe_dump(RING))
    sweep = {"name": "rig", "scene": [{"type": "cuboid", "size_mm": [24, 20, 16], "targets": "ring.yaml"},
                                      {"type": "mesh", "mesh": str(ROOT / "scenes/meshes/cylinder.ply"),
                                       "targets": "ring.yaml"}],
             "capture": CAPTURE, "preprocess": [{"op": "clahe", "clip_limit": [1.0, 2.0]}]}
    (root / "rig.yaml").write_text(yaml.safe_dump(sweep))
    cache = root / "cache"
    assert main(["sweep", str(root / "rig.yaml"), "--out", str(root / "out"), "--cache", str(cache),
                 "--jobs", "2", "--no-progress"]) == 0
    return root, pd.read_csv(root / "out" / "results.csv")


@pytest.fixture(scope="module")
def photographed(rig):
    """The cuboid's capture exported as a lab's folder, then swept as photographs at 20 and 40 degrees."""
    root, table = rig
    assert main(["render", str(root / "rig.yaml"), "--out", str(root / "cache"), "--photos",
                 str(root / "photos")]) == 0
    key = table[table.scene == "cuboid"].capture_key.iloc[0]
    folder = root / "photos" / key
    targets = root / "photos" / f"{key}-targets.yaml"
    sweep = {"name": "lab", "scene": {"type": "photos", "images": str(folder), "angle_step": 15,
                                      "targets": str(targets)},
             "capture": {"angle_step": [15, 30]}, "preprocess": [{"op": "clahe", "clip_limit": 1.0}]}
    (root / "lab.yaml").write_text(yaml.safe_dump(sweep))
    assert main(["sweep", str(root / "lab.yaml"), "--out", str(root / "lab"), "--cache", str(root / "cache"),
                 "--no-progress"]) == 0
    return folder, targets, pd.read_csv(root / "lab" / "results.csv")


def test_every_cell_measures_its_bars_and_the_corners_against_truth(rig):
    _, t = rig
    assert list(t.status) == ["ok"] * 4 and list(t.registered) == [24] * 4
    assert (t.targets_corners_triangulated == 16).all()
    assert (t.bars_mean_abs_pct_error < 0.6).all(), t.bars_mean_abs_pct_error.tolist()
    assert (t.targets_corner_error_mm < 0.5).all(), t.targets_corner_error_mm.tolist()
    assert (t.targets_detection_error_px < 0.6).all(), t.targets_detection_error_px.tolist()
    # The cuboid keeps its own lengths beside the bars; the mesh has only the bars.
    cub, mesh = t[t.scene == "cuboid"], t[t.scene == "mesh-cylinder"]
    assert cub.pct_error_x1.notna().all() and (cub.mean_abs_pct_error != cub.bars_mean_abs_pct_error).all()
    assert (mesh.mean_abs_pct_error == mesh.bars_mean_abs_pct_error).all() and (mesh.reference_length == "d02").all()
    assert (mesh.median_point_error_pct_diag < 1.0).all()  # the cloud's accuracy after alignment


def test_the_exact_model_reads_the_bars_from_the_rendered_images(rig):
    import pycolmap

    from harness.pipeline.measure import Truth
    from harness.targets.spec import parse_targets
    from harness.targets.triangulate import measure_targets

    root, t = rig
    capture = root / "cache" / "captures" / t.capture_key.iloc[0]
    truth = Truth(capture)
    row, detail = measure_targets(pycolmap.Reconstruction(str(capture / "gt_model")), capture / "images",
                                  parse_targets(RING), truth_corners=truth.target_corners, truth_project=truth.project)
    assert row["targets_corners_triangulated"] == 16
    assert row["targets_corner_error_mm"] < 0.3 and row["bars_mean_abs_pct_error"] < 0.3, row
    assert len(detail["corners"]) == 16 and all(len(c["views"]) >= 2 for c in detail["corners"])
    # The markers were detected once, with the capture, and are read back, not detected again.
    from harness.targets.detect import DETECTIONS_FILE, capture_detections, detections

    assert (capture / DETECTIONS_FILE).is_file()
    names = sorted(truth.views)[:3]
    stored, fresh = capture_detections(capture / "images", names, RING["dictionary"]), \
        detections(capture / "images", names, RING["dictionary"])
    assert all(np.allclose(stored[n][0][m], fresh[n][0][m]) for n in names for m in fresh[n][0])


def test_harness_measure_adds_the_bars_of_a_render_with_targets(rig, capsys):
    root, t = rig
    cell = t[t.scene == "mesh-cylinder"].iloc[0]
    assert main(["measure", cell.model_dir, "--scene", cell.render_dir, "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["bars_mean_abs_pct_error"] == pytest.approx(cell.bars_mean_abs_pct_error, abs=1e-9)
    assert row["mean_abs_pct_error"] == row["bars_mean_abs_pct_error"]


def test_photographs_nobody_rendered_for_the_test_agree_with_the_render(rig, photographed):
    _, t = rig
    folder, targets, lab = photographed
    assert sorted(p.name for p in folder.iterdir())[:2] == ["IMG_0001.png", "IMG_0002.png"]
    assert not (folder / "ground_truth.json").exists()
    exported = yaml.safe_load(targets.read_text())
    assert all("on" not in m and True not in m for m in exported["markers"])
    assert list(lab.status[:1]) == ["ok"] and list(lab.n_views) == [24, 12]
    rendered = t[(t.scene == "cuboid") & (t.preprocess_0_clip_limit == 1.0)].iloc[0]
    photos = lab[lab.capture_angle_step == 15].iloc[0]
    for bar in ("d13", "s01", "s23"):  # same pixels, same reconstruction: the same numbers (to the solver)
        assert photos[f"bar_{bar}_pct_error"] == pytest.approx(rendered[f"bar_{bar}_pct_error"], abs=1e-6)
    assert photos.mean_abs_pct_error == pytest.approx(rendered.bars_mean_abs_pct_error, abs=1e-6)
    assert "targets_corner_error_mm" not in lab.columns  # no ground truth on photographs


def test_analyze_gives_the_optimum_per_subject_and_works_on_photographs(rig, photographed):
    root, _ = rig
    assert main(["analyze", str(root / "out")]) == 0
    summary = json.loads((root / "out" / "analysis" / "summary.json").read_text())
    assert [f["axis"] for f in summary["axes"]] == ["preprocess[0].clip_limit"] * 2  # scene is no setting
    assert [f["group"] for f in summary["axes"]] == [{"scene": "cuboid"}, {"scene": "mesh-cylinder"}]
    report = (root / "out" / "analysis" / "report.md").read_text()
    assert "## Optimum per subject" in report and "| `preprocess[0].clip_limit` | mesh-cylinder |" in report
    assert "- One optimum of their own mean |%E| for every measured subject: **" in report
    assert "- One optimum of the scale bars for every subject: **" in report
    assert main(["analyze", str(root / "lab")]) == 0
    assert (root / "lab" / "analysis" / "report.md").is_file()


def test_advise_works_on_the_folder_of_photographs(rig, photographed, tmp_path):
    root, _ = rig
    folder, _, _ = photographed
    assert main(["advise", str(folder), "--angle-step", "15", "--out", str(tmp_path / "advice"),
                 "--threads", "1"]) == 0
    assert any((tmp_path / "advice").iterdir())
    # The photographs sweep's own grid as the candidates, on the folder (--images) and on its capture.
    assert main(["advise", str(root / "lab.yaml"), "--images", str(folder), "--out", str(tmp_path / "a2"),
                 "--threads", "1"]) == 0
    assert main(["advise", str(root / "lab.yaml"), "--cache", str(root / "cache"), "--out", str(tmp_path / "a3"),
                 "--threads", "1"]) == 0
    assert any((tmp_path / "a2").iterdir()) and any((tmp_path / "a3").iterdir())


def test_a_marker_image_is_read_back_from_the_rendered_views(rig):
    """Every rendered view's detections match the true corners' projections (the markers are
    drawn the right way round, at the right place)."""
    import cv2

    from harness.pipeline.measure import Truth
    from harness.targets.detect import detect_markers

    root, t = rig
    capture = root / "cache" / "captures" / t.capture_key.iloc[0]
    truth = Truth(capture)
    errors = []
    for name in sorted(truth.views):
        for mid, uv in detect_markers(cv2.imread(str(capture / "images" / name)), RING["dictionary"]).items():
            errors.append(np.linalg.norm(uv - truth.project(name, truth.target_corners[mid]), axis=1))
    errors = np.concatenate(errors)
    assert len(errors) >= 100 and np.median(errors) < 1.0  # some views see a marker behind the cuboid
