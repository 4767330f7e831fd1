"""Real photographs as they come (Middlebury's dinoSparseRing, shipped in scenes/photos): a set
with no angle step, gaps and odd file orders, an irregular ring from an angles file, ground
truth from calibrated cameras, and known intrinsics held fixed."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pycolmap
import pytest
import yaml

from harness.cli import main
from harness.errors import ConfigError
from harness.subjects.photos import PhotosOptions, choose, read_angles
from harness.sweep.parser import parse_sweep
from harness.truth.cameras import read_truth

ROOT = Path(__file__).resolve().parents[2]
DINO = ROOT / "scenes" / "photos" / "dinoSparseRing"
TRUTH = DINO / "truth"
#: Six neighbouring views (22.5 degrees a step, 112.5 in all) that register with the defaults (the
#: full ring registers these same six: sweeps/dino.yaml): seconds to run.
SIX = [f"dinoSR{k:04d}.png" for k in range(7, 13)]


def folder_of(tmp_path, names, rename=None) -> Path:
    out = tmp_path / "photos"
    out.mkdir(exist_ok=True)
    for n in names:
        shutil.copy(DINO / n, out / (rename(n) if rename else n))
    return out


def sweep_doc(images, **extra) -> dict:
    doc = {"name": "dino", "scene": {"type": "photos", "images": str(images),
                                     "truth": {"model": str(TRUTH), "units": "m"}}, "seeds": [0]}
    for key, value in extra.items():
        doc.setdefault(key, {}).update(value) if isinstance(value, dict) else doc.__setitem__(key, value)
    return doc


def test_the_shipped_set_is_whole_with_its_attribution_and_truth():
    names = sorted(p.name for p in DINO.glob("dinoSR*.png"))
    assert len(names) == 16 and (DINO / "README.md").read_text().count("Seitz") >= 1
    truth = read_truth(TRUTH, "m")
    assert set(truth.names) == set(names) and len(set(truth.cameras)) == 1
    # The ring: every camera about 0.4 m from the object's box centre, steps of about 22.5 degrees.
    box_centre = np.array([-0.0255, 0.02468, -0.02118])
    d = np.linalg.norm(truth.centres - box_centre, axis=1)
    assert 0.3 < d.min() and d.max() < 0.8


def test_a_set_as_it_comes_uses_every_photograph_and_matches_exhaustively(tmp_path):
    photos = folder_of(tmp_path, SIX[:5])
    sweep = parse_sweep(sweep_doc(photos))
    c = sweep.cells[0].config
    assert c.reconstruction.matcher == "exhaustive" and c.capture.n_views == 5
    chosen, skipped = choose(c.scene, c.capture.angle_step)
    assert [p.name for _, p in chosen] == SIX[:5] and skipped == [] and all(math.isnan(a) for a, _ in chosen)
    # The sweep's own matcher wins; an angle step without angles is refused (nothing to step by).
    assert parse_sweep(sweep_doc(photos, reconstruction={"matcher": "sequential"})).cells[0].config \
        .reconstruction.matcher == "sequential"
    with pytest.raises(ConfigError, match="a set as it comes"):
        parse_sweep(sweep_doc(photos, capture={"angle_step": 45}))


@pytest.mark.slow
def test_a_gapped_shuffled_folder_with_odd_names_sweeps_and_measures(tmp_path):
    # Names that sort in another order than the ring, one view missing (a deleted frame).
    order = {n: f"shot-{'zyxwvu'[k]}.png" for k, n in enumerate(SIX)}
    photos = folder_of(tmp_path, [n for n in SIX if n != "dinoSR0010.png"], rename=order.get)
    truth = tmp_path / "truth"
    shutil.copytree(TRUTH, truth)
    text = (truth / "images.txt").read_text()
    for old, new in order.items():
        text = text.replace(old, new)
    (truth / "images.txt").write_text(text)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({
        "name": "gapped", "scene": {"type": "photos", "images": str(photos), "truth": {"model": str(truth)}},
        "reconstruction": {"intrinsics": "known"}, "seeds": [0]}))
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(out), "--cache", str(tmp_path / "c"),
                 "--no-progress"]) == 0
    row = pd.read_csv(out / "results.csv").iloc[0]
    assert row["n_views"] == 5 and row["photos_given"] == 5 and row["registered"] >= 4, row["failure_reason"]
    assert row["pose_rotation_error_median_deg"] < 2.0 and row["pose_centre_error_median_mm"] < 5.0


def test_truth_whose_names_do_not_match_the_photographs_is_refused_before_any_work(tmp_path, capsys):
    photos = folder_of(tmp_path, SIX[:3], rename=lambda n: n.replace("dinoSR00", "IMG_00"))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(sweep_doc(photos)))
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "scene.truth.model" in err and "has no camera for 3 of the 3 photographs, e.g. IMG_0007.png" in err
    assert not (tmp_path / "out").exists()
    doc = sweep_doc(photos)
    doc["scene"]["truth"] = {"model": str(TRUTH), "units": "feet", "colour": 1}
    with pytest.raises(ConfigError) as exc:
        parse_sweep(doc)
    text = str(exc.value)
    assert "scene.truth.units: 'feet' is not accepted; expected one of m, cm, mm" in text
    assert "scene.truth.colour: unknown key" in text
    (tmp_path / "scan.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 2\nend_header\n1 2\n")
    doc = sweep_doc(photos)
    doc["scene"]["truth"]["cloud"] = str(tmp_path / "scan.ply")
    with pytest.raises(ConfigError, match="scene.truth.cloud: .*scan.ply"):
        parse_sweep(doc)


def test_known_intrinsics_need_a_truth(tmp_path):
    photos = folder_of(tmp_path, SIX[:3])
    doc = sweep_doc(photos, reconstruction={"intrinsics": "known"})
    del doc["scene"]["truth"]
    doc["scene"]["targets"] = None
    with pytest.raises(ConfigError, match="'known' takes the cameras of the scene's truth model"):
        parse_sweep(doc)


def test_an_angles_file_orders_an_irregular_ring_and_a_step_takes_the_nearest(tmp_path):
    photos = folder_of(tmp_path, SIX)
    # An irregular ring with a gap: 0, 20, 47, 65, (none within 22.5 of 90), 135, 160 degrees.
    angles = dict(zip(SIX, (0, 20, 47, 65, 135, 160)))
    csv = tmp_path / "angles.csv"
    csv.write_text("name,angle_deg\n" + "".join(f"{n},{a}\n" for n, a in reversed(angles.items())))
    files = sorted(photos.iterdir())
    assert read_angles(csv, files) == {n: float(a) for n, a in angles.items()}
    every = PhotosOptions(images=str(photos), angles=str(csv))
    assert [p.name for _, p in choose(every, 9.0)[0]] == SIX  # by angle, all
    step = PhotosOptions(images=str(photos), angles=str(csv), subsample=True)
    chosen, skipped = choose(step, 45.0)
    # Targets 0, 45, 90, 135, 180, ...: 0 -> the first, 45 -> 47, 90 -> none (65 is 25 away),
    # 135 -> 135, 180 -> 160; 20 and 65 are skipped and named.
    assert [(a, p.name) for a, p in chosen] == [(0.0, SIX[0]), (47.0, SIX[2]), (135.0, SIX[4]), (160.0, SIX[5])]
    assert skipped == [SIX[1], SIX[3]]
    sweep = parse_sweep({"name": "a", "scene": {"type": "photos", "images": str(photos), "angles": str(csv),
                                                "truth": {"model": str(TRUTH)}}, "capture": {"angle_step": [45, 90]}})
    assert [c.config.scene.subsample for c in sweep.cells] == [True, True]
    for bad, why in ((f"name,angle_deg\n{SIX[0]},x\n", "line 2: expected name,angle_deg"),
                     (f"{SIX[0]},1\nnope.png,2\n", "'nope.png' is not a photograph"),
                     (f"{SIX[0]},1\n", "no angle for 5 photograph(s)")):
        csv.write_text(bad)
        with pytest.raises(ValueError, match=r"" + why.replace("(", r"\(").replace(")", r"\)")):
            read_angles(csv, files)


@pytest.fixture(scope="module")
def dino_six(tmp_path_factory):
    """The study on six real photographs: estimated and known intrinsics, with and without a
    0.7 resize, one seed (the CI-sized version of sweeps/dino.yaml)."""
    root = tmp_path_factory.mktemp("dino")
    photos = folder_of(root, SIX)
    doc = sweep_doc(photos, reconstruction={"intrinsics": ["estimate", "known"]})
    doc["preprocess"] = [{"op": "resize", "factor": [1.0, 0.7]}]
    (root / "s.yaml").write_text(yaml.safe_dump(doc))
    assert main(["sweep", str(root / "s.yaml"), "--out", str(root / "out"), "--cache", str(root / "c"),
                 "--no-progress"]) == 0
    return root, pd.read_csv(root / "out" / "results.csv")


def test_known_intrinsics_stay_fixed_scaled_with_the_resize(dino_six):
    root, t = dino_six
    truth = read_truth(TRUTH, "m").cameras[0][3]  # fx, fy, cx, cy at 640 x 480
    for _, row in t[t["reconstruction_intrinsics"] == "known"].iterrows():
        assert row["status"] == "ok", row["failure_reason"]
        rec = pycolmap.Reconstruction(row["model_dir"])
        (cam,) = rec.cameras.values()
        s = cam.width / 640
        assert cam.model.name == "PINHOLE" and cam.width == round(640 * row["preprocess_0_factor"])
        np.testing.assert_allclose(cam.params, np.array(truth) * s, rtol=1e-12)  # not refined
    est = t[t["reconstruction_intrinsics"] == "estimate"]
    for _, row in est.iterrows():
        if row["status"] == "ok":
            (cam,) = pycolmap.Reconstruction(row["model_dir"]).cameras.values()
            assert cam.model.name == "SIMPLE_RADIAL"


def test_every_cell_of_real_photographs_carries_pose_errors_and_analyze_ranks_them(dino_six, capsys):
    root, t = dino_six
    ok = t[t["status"] == "ok"]
    assert len(ok) >= 2 and (ok["photos_given"] == 6).all() and (ok["reference_length"] == "camera baselines").all()
    for col in ("pose_rotation_error_median_deg", "pose_centre_error_median_mm", "pose_auc_5deg",
                "baselines_mean_abs_pct_error"):
        assert ok[col].notna().all(), col
    known = ok[ok["reconstruction_intrinsics"] == "known"]
    assert (known["registered"] >= 5).all() and (known["pose_centre_error_median_mm"] < 5.0).all()
    assert (known["pose_rotation_error_median_deg"] < 1.5).all() and (known["pose_auc_5deg"] > 0.5).all()
    assert (ok["mean_abs_pct_error"] == ok["baselines_mean_abs_pct_error"]).all()
    assert main(["analyze", str(root / "out")]) == 0
    summary = json.loads((root / "out" / "analysis" / "summary.json").read_text())
    assert {a["axis"] for a in summary["axes"]} == {"reconstruction.intrinsics", "preprocess[0].factor"}
    capsys.readouterr()
    # The same model measured by the command, as COLMAP's model comparer would.
    row = known.iloc[0]
    assert main(["measure", row["model_dir"], "--truth", str(TRUTH), "--json"]) == 0
    measured = json.loads(capsys.readouterr().out)
    assert measured["pose_centre_error_median_mm"] == pytest.approx(row["pose_centre_error_median_mm"], rel=1e-9)


@pytest.mark.slow
def test_a_rendered_capture_exported_as_photographs_sweeps_to_the_rendered_cells_model(tmp_path, capsys):
    """Rehearsal: render --photos writes the images, the true cameras and the scan; swept as a
    lab's calibrated set (the same matcher and order) it gives the rendered cell's model, so the
    pose errors against the exported truth are the rendered cell's."""
    from harness.render.capture import photo_sources
    from harness.truth.accuracy import measure_poses

    sweep = tmp_path / "r.yaml"
    sweep.write_text("name: r\nscene: {type: cuboid, size_mm: [60, 40, 30]}\n"
                     "capture: {angle_step: 15, resolution: [320, 240], spp: 2, noise: 0.005}\nseeds: [0]\n")
    cache = tmp_path / "cache"
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "rendered"), "--cache", str(cache),
                 "--no-progress"]) == 0
    rendered = pd.read_csv(tmp_path / "rendered" / "results.csv").iloc[0]
    assert rendered["status"] == "ok"
    assert main(["render", str(sweep), "--out", str(cache), "--photos", str(tmp_path / "photos")]) == 0
    key = rendered["capture_key"]
    exported = tmp_path / "photos" / key
    truth = read_truth(tmp_path / "photos" / f"{key}-truth", "mm")
    assert len(truth.names) == 24 and (tmp_path / "photos" / f"{key}-scan.ply").stat().st_size > 1000
    lab = tmp_path / "lab.yaml"
    lab.write_text(yaml.safe_dump({"name": "lab", "scene": {
        "type": "photos", "images": str(exported),
        "truth": {"model": str(tmp_path / "photos" / f"{key}-truth"), "units": "mm",
                  "cloud": str(tmp_path / "photos" / f"{key}-scan.ply")}},
        "reconstruction": {"matcher": "sequential"}, "seeds": [0]}))
    assert main(["sweep", str(lab), "--out", str(tmp_path / "lab"), "--cache", str(cache), "--no-progress"]) == 0
    row = pd.read_csv(tmp_path / "lab" / "results.csv").iloc[0]
    assert row["status"] == "ok" and row["registered"] == rendered["registered"] == 24
    # The rendered cell's own model against the exported truth (its views named as exported).
    names = {f"view_{k:03d}.png": f"IMG_{k + 1:04d}.png" for k in range(24)}
    own = measure_poses(pycolmap.Reconstruction(rendered["model_dir"]), truth, names)
    for col in ("pose_rotation_error_median_deg", "pose_centre_error_median_mm", "pose_auc_1deg",
                "baselines_mean_abs_pct_error"):
        assert row[col] == pytest.approx(own[col], rel=1e-6, abs=1e-9), col
    assert row["pose_centre_error_median_mm"] < 1.0 and row["pose_rotation_error_median_deg"] < 0.5
    # The rendered cell's camera errors, computed by its own alignment, agree to a few tenths.
    assert abs(row["pose_rotation_error_median_deg"] - rendered["mean_rotation_error_deg"]) < 0.3
    # The scan: the sparse points lie on the cuboid's surface within a fraction of a millimetre.
    assert row["cloud_accuracy_median_mm"] < 0.5 and row["cloud_completeness_pct_5mm"] > 10
    assert set(photo_sources(Path(row["render_dir"])).values()) == set(truth.names)


@pytest.mark.slow
def test_refining_the_principal_point_moves_it_and_the_default_keeps_it(dino_six, tmp_path):
    root, t = dino_six
    est = t[(t["reconstruction_intrinsics"] == "estimate") & (t["preprocess_0_factor"] == 1.0)].iloc[0]
    (cam,) = pycolmap.Reconstruction(est["model_dir"]).cameras.values()
    assert tuple(cam.params[1:3]) == (320.0, 240.0)  # COLMAP's default: the image centre, kept
    photos = root / "photos"
    doc = sweep_doc(photos, reconstruction={"refine_principal_point": True})
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(doc))
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--cache", str(root / "c"),
                 "--no-progress"]) == 0
    row = pd.read_csv(tmp_path / "out" / "results.csv").iloc[0]
    (cam,) = pycolmap.Reconstruction(row["model_dir"]).cameras.values()
    assert np.hypot(cam.params[1] - 320.0, cam.params[2] - 240.0) > 0.5  # refined away from the centre


@pytest.mark.slow
def test_mixed_exposures_sweep_and_record_what_registered(tmp_path):
    """Two of six photographs 40 % darker: the folder is taken as it is (nothing refused), and
    the row records what SfM made of it: here all six register, with camera centres 1.5 mm off
    (1.6 mm at one exposure). The same two darker photographs in a five-photograph gapped folder
    cost two registrations (3 of 5): on this untextured object exposure matters near the limit."""
    import cv2

    photos = folder_of(tmp_path, SIX)
    for name in (SIX[1], SIX[4]):
        image = cv2.imread(str(photos / name))
        cv2.imwrite(str(photos / name), (image * 0.6).astype(np.uint8))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(sweep_doc(photos, reconstruction={"intrinsics": "known"})))
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--cache", str(tmp_path / "c"),
                 "--no-progress"]) == 0
    row = pd.read_csv(tmp_path / "out" / "results.csv").iloc[0]
    assert row["n_views"] == 6 and row["registered"] >= 5
    assert row["pose_alignment_cameras"] == row["registered"] and row["pose_centre_error_median_mm"] < 10.0


def test_the_truth_and_measure_commands_refuse_what_they_cannot_use(tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("a lab's notes")
    par = DINO / "dinoSR_par.txt"
    assert main(["truth", "middlebury", str(par), "--out", str(tmp_path / "full")]) == 2
    assert "not an empty folder" in capsys.readouterr().err and (tmp_path / "full" / "mine.txt").read_text() == "a lab's notes"
    assert main(["truth", "middlebury", str(par), "--out", str(tmp_path / "t"), "--size", "0", "480"]) == 2
    assert "--size 0 480" in capsys.readouterr().err and not (tmp_path / "t").exists()
    (tmp_path / "bad_par.txt").write_text("1\nx.png 1 2\n")
    assert main(["truth", "middlebury", str(tmp_path / "bad_par.txt"), "--out", str(tmp_path / "t")]) == 2
    assert "line 2: expected a name and 21 numbers" in capsys.readouterr().err
    assert main(["truth", "middlebury", str(par), "--out", str(tmp_path / "t")]) == 0
    assert "16 calibrated cameras (1 distinct)" in capsys.readouterr().out
    model = tmp_path / "t"  # any COLMAP model: the truth itself has no points, so it is refused as a model
    for argv in (["measure", str(model)], ["measure", str(model), "--scene", str(tmp_path), "--truth", str(TRUTH)]):
        assert main(argv) == 2
        assert "give --scene RENDER_DIR or --truth MODEL_DIR" in capsys.readouterr().err
