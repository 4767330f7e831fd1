"""The dense stage (harness.pipeline.dense) and measurement on dense points (harness.pipeline.measure).

Known answers: SGBM depth of a textured plane seen by exact cameras; fusion keeping exactly
the points its neighbours confirm; dense points sampled from a render's true surfaces measure
the cuboid to < 0.05 %, a 2 % stretch along x reads -2 % on the x lengths and nothing elsewhere,
and a plateau on a face reads as its flatness error. End to end: a plain cuboid that the sparse
model cannot measure is measured from dense points.
"""

import math
import textwrap
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from harness.options import DenseOptions
from harness.pipeline import dense

W, H, F = 320, 240, 400.0
ROOT = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------------------------
# A textured plane seen by exact pinhole cameras


def _camera():
    import pycolmap

    return pycolmap.Camera(model="SIMPLE_RADIAL", width=W, height=H, params=[F, W / 2, H / 2, 0.0])


def _look(C):
    z = -C / np.linalg.norm(C)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return R, -R @ C


def _plane(tilt_deg: float, axis: str):
    t = math.radians(tilt_deg)
    if axis == "h":  # turned about the vertical: depth changes along image rows
        return np.array([math.sin(t), -math.cos(t), 0]), np.array([math.cos(t), math.sin(t), 0]), np.array([0, 0, 1.0])
    return np.array([0, -math.cos(t), math.sin(t)]), np.array([1.0, 0, 0]), np.array([0, math.sin(t), math.cos(t)])


def _render_plane(R, t, n, e1, e2, texture, mm_per_texel=0.2):
    cam = _camera()
    pix = dense._pixel_grid(W, H)
    rays = dense._rays(cam, pix) @ R
    C = -R.T @ t
    X = C + rays * (-(C @ n) / (rays @ n))[:, None]
    half = texture.shape[0] / 2
    tu = (X @ e1 / mm_per_texel + half - 0.5).reshape(H, W).astype(np.float32)
    tv = (X @ e2 / mm_per_texel + half - 0.5).reshape(H, W).astype(np.float32)
    image = cv2.remap(texture, tu, tv, cv2.INTER_LINEAR)
    image += np.random.default_rng(abs(hash(tuple(np.round(C, 3))))).normal(0, 2.0, image.shape)  # sensor noise
    return np.clip(image, 0, 255).astype(np.uint8), (X @ R.T + t)[:, 2].reshape(H, W)


@pytest.fixture(scope="module")
def texture():
    rng = np.random.default_rng(0)
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (1200, 1200)).astype(np.float32), (0, 0), 4.0)
    return cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)


def _views(n, e1, e2, angles=(-10.0, 0.0, 10.0), distance=230.0):
    grid = np.array([x * e1 + z * e2 for x in np.linspace(-25, 25, 6) for z in np.linspace(-20, 20, 5)])
    out = []
    for k, a in enumerate(angles):
        a = math.radians(a)
        R, t = _look(np.array([distance * math.sin(a), -distance * math.cos(a), 0.0]))
        out.append(dense._View(f"v{k}", _camera(), R, t, grid))
    return out


@pytest.mark.parametrize("tilt,axis", [(0, "h"), (30, "h"), (30, "v")])
@pytest.mark.parametrize("partner", [2, 0])  # to the right, and to the left (matched mirrored)
def test_sgbm_depth_of_a_textured_plane_with_exact_cameras(texture, tilt, axis, partner):
    n, e1, e2 = _plane(tilt, axis)
    views = _views(n, e1, e2)
    rendered = [_render_plane(v.R, v.t, n, e1, e2, texture) for v in views]
    rect = dense.rectify(views[1], views[partner])
    assert rect.mirrored == (partner == 0)
    depth = dense.depth_map(views[1], views[partner], rendered[1][0], rendered[partner][0],
                            DenseOptions(enabled=True))
    ok = np.isfinite(depth)
    assert ok.mean() > 0.6  # all but the rectification borders and the matcher's margin
    rel = (depth[ok] - rendered[1][1][ok]) / rendered[1][1][ok]
    # 10 degrees of baseline at 230 mm: 1e-3 of depth is about 0.07 px of disparity.
    assert abs(np.median(rel)) < 1e-3
    assert np.median(np.abs(rel)) < 4e-3


def test_a_plain_image_matches_nowhere_and_noise_is_measured():
    rng = np.random.default_rng(1)
    flat = np.clip(128 + rng.normal(0, 3.0, (H, W)), 0, 255)
    assert dense.noise_sigma(flat) == pytest.approx(3.0, rel=0.1)
    assert not dense.textured(flat.astype(np.uint8), 11, dense.noise_sigma(flat), 2.0).any()
    ramp = np.tile(np.linspace(0, 255, W), (H, 1))
    assert dense.noise_sigma(ramp) < 1e-9  # smooth content is not noise


def test_fusion_keeps_exactly_the_points_its_neighbours_confirm():
    n, e1, e2 = _plane(0, "h")
    views = _views(n, e1, e2, angles=(-10.0, 0.0, 10.0))
    truth = [_render_plane(v.R, v.t, n, e1, e2, np.zeros((1200, 1200), np.float32))[1].astype(np.float32)
             for v in views]
    depths = {k: d.copy() for k, d in enumerate(truth)}
    depths[0][:, : W // 2] *= 1.05  # view 0 disagrees over the left half of its image
    options = DenseOptions(enabled=True, min_views=3, stride=4, depth_tolerance=0.01)
    X, pix = dense.fuse_view(1, views, depths, [0, 2], options)
    # Kept: view 1's pixels that view 0 sees where it still agrees; each point on the plane y = 0
    # (within the depth step across one pixel of a neighbour's map, where its estimate is read).
    assert len(X) > 0
    np.testing.assert_allclose(X[:, 1], 0, atol=0.05)
    uv, _ = dense._project(views[0], X)
    assert (uv[:, 0] >= W // 2 - 1).all()
    everything = dense.fuse_view(1, views, {k: d for k, d in enumerate(truth)}, [0, 2], options)[0]
    assert len(everything) > len(X)
    alone = dense.fuse_view(1, views, depths, [0, 2], DenseOptions(enabled=True, min_views=1, stride=4))[0]
    assert len(alone) == (W // 4) * (H // 4)


def test_partners_and_ring_neighbours():
    assert dense.ring_neighbours(10, 0, 2) == [9, 1, 8, 2]
    assert dense.ring_neighbours(3, 1, 5) == [0, 2]
    n, e1, e2 = _plane(0, "h")
    views = _views(n, e1, e2, angles=(0.0, 5.0, 10.0, 15.0, 20.0))
    assert dense.choose_partners(views, 10.0) == [2, 3, 4, 1, 2]
    assert dense.choose_partners(views[:1] + views[:1], 10.0) == [None, None]  # no baseline


def _cloud(n=50, seed=0):
    rng = np.random.default_rng(seed)
    return dense.DenseCloud(rng.normal(size=(n, 3)), rng.integers(0, 255, (n, 3)).astype(np.uint8),
                            rng.integers(0, 3, n).astype(np.int32), rng.uniform(0, 100, (n, 2)).astype(np.float32),
                            ("a.png", "b.png", "c.png"), (100, 80))


def test_ply_round_trip_and_a_foreign_ply(tmp_path):
    cloud = _cloud()
    dense.write_ply(tmp_path / "d.ply", cloud)
    back = dense.read_ply(tmp_path / "d.ply")
    np.testing.assert_allclose(back.xyz, cloud.xyz.astype(np.float32))
    np.testing.assert_array_equal(back.view, cloud.view)
    np.testing.assert_array_equal(back.rgb, cloud.rgb)
    assert back.names == cloud.names and back.image_size == cloud.image_size
    ascii_ply = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n" \
                "end_header\n1 2 3\n4 5 6\n"
    (tmp_path / "other.ply").write_text(ascii_ply)
    other = dense.read_ply(tmp_path / "other.ply")
    np.testing.assert_allclose(other.xyz, [[1, 2, 3], [4, 5, 6]])
    assert (other.view == -1).all()  # no source recorded
    for bad in ("not a ply", "ply\nformat binary_middle_endian 1.0\nelement vertex 1\nproperty float x\nend_header\n",
                "ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\nend_header\n"):
        (tmp_path / "bad.ply").write_text(bad)
        with pytest.raises(ValueError):
            dense.read_ply(tmp_path / "bad.ply")


def test_the_backend_is_chosen_by_a_safe_probe(monkeypatch):
    monkeypatch.setattr(dense, "patchmatch_available", lambda: False)
    assert dense.choose_backend(DenseOptions(backend="auto")) == "sgbm"
    with pytest.raises(dense.DenseError, match="CUDA"):
        dense.choose_backend(DenseOptions(backend="patchmatch"))
    monkeypatch.setattr(dense, "patchmatch_available", lambda: True)
    assert dense.choose_backend(DenseOptions(backend="auto")) == "patchmatch"
    assert dense.choose_backend(DenseOptions(backend="sgbm")) == "sgbm"


def test_patchmatch_is_unavailable_on_a_cpu_build():
    import pycolmap

    assert dense.patchmatch_available() == (bool(getattr(pycolmap, "has_cuda", False))
                                            and pycolmap.get_num_cuda_devices() > 0)


# --------------------------------------------------------------------------------------------
# Measurement on dense points: known answers on a render's true surfaces


def _truth_cloud(truth, stride=1):
    """Dense points exactly on the true surfaces: every subject or turntable pixel of every view."""
    xyz, view, pixel = [], [], []
    skip = (truth.part_ids["none"], truth.part_ids["backdrop"])
    names = tuple(sorted(truth.views))
    for k, name in enumerate(names):
        labels, pos = truth.labels(name), truth.positions(name)
        rows, cols = np.nonzero(~np.isin(labels, skip))
        sel = (rows % stride == 0) & (cols % stride == 0)
        rows, cols = rows[sel], cols[sel]
        xyz.append(pos[rows, cols].astype(float))
        view.append(np.full(len(rows), k, np.int32))
        pixel.append(np.c_[cols + 0.5, rows + 0.5].astype(np.float32))
    xyz = np.concatenate(xyz)
    return dense.DenseCloud(xyz, np.zeros((len(xyz), 3), np.uint8), np.concatenate(view), np.concatenate(pixel),
                            names, (truth.width, truth.height))


def test_true_dense_points_measure_the_cuboid_exactly(tiny_render):
    from harness.pipeline.measure import Truth, measure_dense

    truth = Truth(tiny_render.path)
    row = measure_dense(_truth_cloud(truth), truth)
    assert row["dense_mean_abs_pct_error"] < 0.05
    assert row["dense_median_point_error_pct_diag"] < 0.01
    for face in ("+x", "-x", "+y", "-y", "top"):
        assert row[f"dense_points_{face}"] > 100
        assert row[f"dense_flatness_{face}_mm"] < 0.01
        assert row[f"dense_coverage_{face}_pct"] > 90


def test_a_two_percent_stretch_along_x_is_recovered(tiny_render):
    from harness.pipeline.measure import Truth, measure_dense

    truth = Truth(tiny_render.path)
    cloud = _truth_cloud(truth)
    cloud.xyz[:, 0] *= 1.02
    row = measure_dense(cloud, truth)  # scaled to y1: x reads 2 % long, y and z exact
    assert row["dense_pct_error_x1"] == pytest.approx(-2.0, abs=0.05)
    assert row["dense_pct_error_x2"] == pytest.approx(-2.0, abs=0.05)
    for name in ("y2", "z1", "z2"):
        assert row[f"dense_pct_error_{name}"] == pytest.approx(0.0, abs=0.05)


def test_face_offsets_find_a_face_pushed_out(tiny_render):
    """scripts/face_offsets.py's known answer: the true surface reads 0 on every part, and the
    +x face's points moved 0.5 mm along +x read +0.5 there and 0 elsewhere (the robust
    similarity is held by the other parts)."""
    import importlib.util

    from harness.pipeline.measure import Truth, label_dense

    spec = importlib.util.spec_from_file_location("face_offsets", ROOT / "scripts" / "face_offsets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    truth = Truth(tiny_render.path)
    points = label_dense(_truth_cloud(truth), truth)
    exact = {name: med for name, _, med, _, _ in module.face_offsets(points, truth)}
    assert set(exact) >= {"turntable", "+x", "-x", "+y", "-y", "top"}
    assert all(abs(v) < 0.01 for v in exact.values())
    plus_x = points.part == points.part_ids["+x"]
    points.xyz[plus_x, 0] += 0.5
    moved = {name: med for name, _, med, _, _ in module.face_offsets(points, truth)}
    assert moved["+x"] == pytest.approx(0.5, abs=0.02)
    assert all(abs(v) < 0.02 for name, v in moved.items() if name != "+x")


def test_face_offsets_refuses_what_is_not_a_cell(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "table.md"
    bad = tmp_path / "cell"
    bad.mkdir()
    for record in (None, "{not json", '{"render_dir": "%s"}' % (tmp_path / "nowhere")):
        if record is not None:
            (bad / "record.json").write_text(record)
        proc = subprocess.run([sys.executable, "scripts/face_offsets.py", str(bad), "--out", str(out)], cwd=ROOT,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and str(bad) in proc.stderr and "Traceback" not in proc.stderr
        assert not out.exists()


def test_a_plateau_on_a_face_is_its_flatness_error(tiny_render):
    from harness.pipeline.measure import Truth, measure_dense

    truth = Truth(tiny_render.path)
    cloud = _truth_cloud(truth)
    x, y, z = cloud.xyz.T
    on_face = np.abs(x - 30) < 1e-3
    plateau = on_face & (np.abs(y) < 8) & (np.abs(z - 15) < 6)
    assert 0.05 < plateau.sum() / on_face.sum() < 0.5
    cloud.xyz[plateau, 0] += 0.4
    row = measure_dense(cloud, truth)
    assert row["dense_flatness_+x_mm"] == pytest.approx(0.4, rel=0.05)
    assert row["dense_flatness_-x_mm"] < 0.01
    assert row["dense_flatness_max_pct"] == pytest.approx(row["dense_flatness_+x_pct"])


# --------------------------------------------------------------------------------------------
# End to end: a plain cuboid


@pytest.mark.slow
def test_the_dense_stage_measures_a_plain_cuboid_the_sparse_model_cannot(tmp_path, capsys):
    from harness.cli import main

    sweep = tmp_path / "plain.yaml"
    sweep.write_text(textwrap.dedent("""
        name: plain
        scene: {type: cuboid, size_mm: [60, 40, 30], texture: plain}
        capture: {angle_step: 15, resolution: [320, 240], spp: 4, noise: 0.005}
        dense: true
        seeds: [0]
    """))
    out, cache = tmp_path / "out", tmp_path / "cache"
    args = ["sweep", str(sweep), "--out", str(out), "--cache", str(cache), "--no-progress"]
    assert main(args) == 0
    row = pd.read_csv(out / "results.csv").iloc[0]
    assert row.status == "ok" and row.registered == 24
    assert math.isnan(row.mean_abs_pct_error)  # too few sparse points on the plain faces
    assert "unmeasurable" in row.measure_notes
    assert row.dense_mean_abs_pct_error < 15
    assert all(row[f"dense_points_{f}"] > 20 for f in ("+x", "-x", "+y", "-y", "top"))  # the faces' edges
    cell = next((out / "cells").iterdir())
    cloud = dense.read_ply(cell / "dense.ply")
    assert len(cloud) == row.dense_points
    # harness measure reads the same cloud (its file holds float32) to the same numbers, and another tool's PLY (no
    # source pixels: each point is labelled in the nearest view that sees it) is measured too.
    import json

    capsys.readouterr()
    assert main(["measure", str(cell / "sparse" / "0"), "--scene", row.render_dir, "--dense",
                 str(cell / "dense.ply"), "--json"]) == 0
    measured = json.loads(capsys.readouterr().out)
    assert measured["dense_mean_abs_pct_error"] == pytest.approx(row.dense_mean_abs_pct_error, rel=1e-4)  # float32 file
    foreign = tmp_path / "fused.ply"
    foreign.write_text("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
                       "property float z\nend_header\n" % len(cloud)
                       + "".join("%.6f %.6f %.6f\n" % tuple(p) for p in cloud.xyz))
    assert main(["measure", str(cell / "sparse" / "0"), "--scene", row.render_dir, "--dense", str(foreign),
                 "--json"]) == 0
    other = json.loads(capsys.readouterr().out)
    assert other["dense_points"] == len(cloud)
    assert other["dense_mean_abs_pct_error"] < 15
    # A rerun of the cell (its record removed) takes the cloud from the cache.
    (cell / "record.json").unlink()
    assert main(args) == 0
    again = pd.read_csv(out / "results.csv").iloc[0]
    assert again.dense_mean_abs_pct_error == row.dense_mean_abs_pct_error
    assert "seconds_dense_load" in again and math.isfinite(again.seconds_dense_load)


# --------------------------------------------------------------------------------------------
# The sweep file's dense section


def _sweep(extra: str):
    import yaml

    from harness.sweep.parser import parse_sweep

    return parse_sweep(yaml.safe_load("name: d\nscene: {type: cuboid}\n" + extra))


def test_dense_true_turns_the_stage_on_and_a_list_sweeps_it():
    assert _sweep("dense: true").cells[0].config.dense.enabled
    cells = _sweep("dense: {enabled: [false, true], stride: 4}").cells
    assert [c.config.dense.enabled for c in cells] == [False, True]
    assert all(c.config.dense.stride == 4 for c in cells)
    assert [a.path for a in _sweep("dense: [false, true]").axes] == ["dense.enabled"]


def test_a_bad_dense_option_is_refused_with_its_key():
    from harness.errors import ConfigError

    for text, key in (("dense: {stride: 0}", "dense.stride"), ("dense: {block_size: 4}", "dense.block_size"),
                      ("dense: {backend: gpu}", "dense.backend"), ("dense: {window: 2, typo: 1}", "dense.typo")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            _sweep(text)


def test_a_sweep_without_the_stage_keeps_its_cell_ids():
    # The dense options are left out of the hash while the stage is off, so every result made
    # before the stage existed keeps its cell id and cache.
    off, on = _sweep(""), _sweep("dense: true")
    assert off.cells[0].cell_id == _sweep("dense: false").cells[0].cell_id
    assert "dense" not in off.cells[0].config.to_dict()
    assert off.cells[0].cell_id != on.cells[0].cell_id


def test_silhouette_fringes_are_dropped_and_plain_regions_are_not_discontinuities():
    disp = np.full((40, 60), 20.0)
    disp[:, 30:] = 5.0  # a silhouette: 15 px of disparity jump at column 30
    disp[5, 5] = np.nan  # an isolated unmatched pixel is no region
    rejected = np.zeros(disp.shape, bool)
    rejected[20:30, 10:20] = True  # an occlusion the matcher rejected
    plain = np.zeros(disp.shape, bool)
    bad = dense.near_discontinuity(disp, rejected, 2)
    cols = np.flatnonzero(bad[0])
    assert cols.tolist() == [27, 28, 29, 30, 31, 32]
    assert bad[18:32, 8:22].all() and not bad[10, 10] and not bad[5, 8]
    smooth = np.tile(np.arange(60) * 2.5, (40, 1))  # a slanted surface steps 2.5 px per pixel
    assert not dense.near_discontinuity(smooth, plain, 2).any()


def _ball_bar(spheres):
    from harness.subjects.mesh import Mesh, MeshOptions
    from harness.sweep.presets import SCENES_DIR

    return Mesh(MeshOptions(mesh=str(SCENES_DIR / "meshes" / "ball-bar.ply"), spheres=spheres))


def test_ball_bar_figures_from_points_on_its_spheres():
    from harness.subjects.base import PointTruth

    spheres = ((-30.0, 0.0, 22.0, 20.0), (30.0, 0.0, 22.0, 20.0))
    rng = np.random.default_rng(0)
    pts, gts = [], []
    for x, y, z, d in spheres:
        v = rng.normal(size=(500, 3))
        v = v[v[:, 2] > -0.5]  # the camera sees the upper part
        p = np.array([x, y, z]) + d / 2 * v / np.linalg.norm(v, axis=1, keepdims=True)
        pts.append(p)
        gts.append(p)
    bar = np.c_[rng.uniform(-18, 18, 200), np.zeros(200), np.full(200, 25.0)]  # the bar's top: no sphere's
    xyz = np.concatenate(pts + [bar])
    gt = np.concatenate(gts + [bar])
    ids = {"none": 0, "turntable": 1, "backdrop": 2, "mesh": 3}

    def measured(model):
        return _ball_bar(spheres).vdi(PointTruth(np.arange(len(xyz)), model, np.full(len(xyz), 3), gt,
                                                 np.ones(len(xyz)), ids), 2.0)

    exact = measured(xyz / 2.0)  # a model at half scale: 2 mm per unit
    assert exact["sphere_0_points"] == len(pts[0]) and exact["sphere_1_points"] == len(pts[1])
    for k in (0, 1):
        assert exact[f"sphere_{k}_form_mm"] == pytest.approx(0, abs=1e-9)
        assert exact[f"sphere_{k}_size_mm"] == pytest.approx(0, abs=1e-9)
    assert exact["sphere_spacing_0_1_mm"] == pytest.approx(0, abs=1e-9)
    moved = xyz.copy()
    moved[len(pts[0]):len(pts[0]) + len(pts[1]), 0] += 0.5  # sphere 1 reconstructed 0.5 mm further out
    assert measured(moved / 2.0)["sphere_spacing_0_1_mm"] == pytest.approx(0.5, abs=1e-9)
    assert math.isnan(_ball_bar(spheres).vdi(PointTruth(np.arange(3), xyz[:3], np.full(3, 3), gt[:3],
                                                        np.ones(3), ids), 2.0)["sphere_0_form_mm"])


def test_spheres_are_checked_where_the_sweep_gives_them():
    from harness.errors import ConfigError

    base = "name: b\nscene: {preset: scenes/ball-bar.yaml, spheres: %s}\n"
    import yaml

    from harness.sweep.parser import parse_sweep

    ok = parse_sweep(yaml.safe_load(base % "[{centre_mm: [-30, 0, 22], diameter_mm: 20}]"))
    assert ok.cells[0].config.scene.spheres == ((-30.0, 0.0, 22.0, 20.0),)
    for bad, key in (("[{centre_mm: [0, 0], diameter_mm: 20}]", r"spheres\[0\]\.centre_mm"),
                     ("[{centre_mm: [0, 0, 22], diameter_mm: -1}]", r"spheres\[0\]\.diameter_mm"),
                     ("[{centre: [0, 0, 22]}]", r"spheres\[0\]"),
                     ("[{centre_mm: [0, 0, 200], diameter_mm: 20}]", r"spheres\[0\].*does not fit")):
        with pytest.raises(ConfigError, match=key):
            parse_sweep(yaml.safe_load(base % bad))


def test_the_analysis_can_rank_by_the_dense_measurement():
    from harness.analysis.load import on_dense_points
    from harness.errors import ConfigError

    table = pd.DataFrame({"cell_id": ["a", "b"], "mean_abs_pct_error": [math.nan, 0.2],
                          "pct_error_x1": [math.nan, 0.1], "dense_mean_abs_pct_error": [0.8, 0.5],
                          "dense_pct_error_x1": [0.7, 0.4], "dense_flatness_top_mm": [0.3, 0.2],
                          "dense_points": [1000, 2000], "first3_pct_inliers": [90.0, 95.0]})
    dense_table = on_dense_points(table)
    assert dense_table["mean_abs_pct_error"].tolist() == [0.8, 0.5]
    assert dense_table["pct_error_x1"].tolist() == [0.7, 0.4]
    assert dense_table["flatness_top_mm"].tolist() == [0.3, 0.2]
    assert dense_table["first3_pct_inliers"].tolist() == [90.0, 95.0]  # what the images gave, unchanged
    assert table["mean_abs_pct_error"].isna().iloc[0]  # the table read is not changed
    with pytest.raises(ConfigError, match="dense: true"):
        on_dense_points(table.drop(columns=["dense_mean_abs_pct_error"]))


def test_patchmatch_on_a_machine_without_cuda_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    from harness.cli import main

    monkeypatch.setattr(dense, "patchmatch_available", lambda: False)
    sweep = tmp_path / "pm.yaml"
    sweep.write_text("name: pm\nscene: {type: cuboid}\ncapture: {resolution: [64, 48], angle_step: 90}\n"
                     "dense: {enabled: true, backend: patchmatch}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--cache", str(tmp_path / "cache")]) == 2
    err = capsys.readouterr().err
    assert "dense.backend: 'patchmatch' needs pycolmap built with CUDA" in err and "Traceback" not in err
    assert not out.exists() and not (tmp_path / "cache").exists()
