"""The HTML report: the 3D view's geometry on a hand-made model whose truth is known (an exact
model drawn in the truth's frame puts every camera on its true centre), the page's safety, and
the page in headless Chromium (loads without a console error, the 3D canvas draws, tables sort)."""

import json
import shutil
import subprocess
import textwrap

import numpy as np
import pandas as pd
import pytest

from harness.analysis.report import analyze
from harness.analysis.viewer import frustum, frustum_lines, subsample
from harness.truth.cameras import write_truth_model

N_CAMERAS = 8
CAMERA = ("SIMPLE_PINHOLE", 64, 48, (60.0, 32.0, 24.0))


def _looking_at_origin(C):
    z = -C / np.linalg.norm(C)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def _ring(radius=200.0, height=80.0):
    a = np.radians(np.arange(N_CAMERAS) * 360 / N_CAMERAS)
    C = np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(N_CAMERAS, height)])
    R = np.stack([_looking_at_origin(c) for c in C])
    return R, C


def _model(folder, R, C, points):
    import pycolmap

    rec = pycolmap.Reconstruction()
    model, w, h, params = CAMERA
    rec.add_camera_with_trivial_rig(pycolmap.Camera(model=model, width=w, height=h, params=list(params), camera_id=1))
    for k, (r, c) in enumerate(zip(R, C), start=1):
        image = pycolmap.Image(name=f"view_{k - 1:03d}.png", camera_id=1, image_id=k)
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(pycolmap.Rotation3d(r), -r @ c))
    for i, p in enumerate(points):
        rec.add_point3D(np.asarray(p, float), pycolmap.Track(), np.array([200, 100 + i % 100, 50], np.uint8))
    folder.mkdir(parents=True)
    rec.write(str(folder))


S, T = 0.01, np.array([3.0, -2.0, 0.5])  # the model's frame: the truth's scaled by 0.01 and moved


@pytest.fixture
def results(tmp_path):
    """A results folder of two cells (one ok with a model, one failed) and a render folder with
    the true cameras: the model is the truth in another frame, exactly."""
    R, C = _ring()
    render = tmp_path / "cache" / "captures" / "abc"
    write_truth_model(render / "gt_model", [f"view_{k:03d}.png" for k in range(N_CAMERAS)], R,
                      [-r @ c for r, c in zip(R, C)], [CAMERA] * N_CAMERAS)
    (render / "images").mkdir()
    points = np.random.default_rng(0).uniform(-20, 20, (300, 3))
    out = tmp_path / "results" / "tiny"
    cell = "0000-angle45-s0-aaaa"
    _model(out / "cells" / cell / "sparse" / "0", R, C * S + T, points * S + T)
    from harness.store.ply import DenseCloud, write_ply

    dense = np.random.default_rng(1).uniform(-10, 10, (40, 3))
    write_ply(out / "cells" / cell / "dense.ply", DenseCloud(dense * S + T, np.full((40, 3), 128, np.uint8),
                                                             np.zeros(40, np.int32), np.zeros((40, 2), np.float32),
                                                             ("view_000.png",), (64, 48)))
    (out / "sweep.yaml").write_text(textwrap.dedent("""
        name: tiny
        scene: {type: cuboid}
        capture: {angle_step: [45, 90]}
    """))
    pd.DataFrame([
        {"cell_id": cell, "seed": 0, "status": "ok", "failure_stage": "", "failure_reason": "",
         "capture_angle_step": 45.0, "mean_abs_pct_error": 0.25, "first3_pct_inliers": 90.0,
         "first3_pct_matched": 30.0, "first3_features": 1000.0, "registered": 8, "n_views": 8,
         "model_dir": str(out / "cells" / cell / "sparse" / "0"), "render_dir": str(render)},
        {"cell_id": "0001-angle90-s0-bbbb", "seed": 0, "status": "failed", "failure_stage": "mapping",
         "failure_reason": "<img src=x onerror=alert(1)>", "capture_angle_step": 90.0,
         "mean_abs_pct_error": float("nan"), "first3_pct_inliers": 80.0, "first3_pct_matched": 20.0,
         "first3_features": 900.0, "registered": 0, "n_views": 4, "model_dir": "", "render_dir": str(render)},
    ]).to_csv(out / "results.csv", index=False)
    return out, C, points, dense


def test_subsample_and_frustum_hand_worked():
    assert list(subsample(5, 10)) == [0, 1, 2, 3, 4]
    assert list(subsample(10, 4)) == [0, 3, 6, 9]
    # A camera at the origin looking along +z, f = 10 px, 20 x 10 image, centre (10, 5), depth 2:
    # the corner (0, 0) is at ((0 - 10) / 10, (0 - 5) / 10, 1) x 2 = (-2, -1, 2).
    p = frustum(np.eye(3), np.zeros(3), (20, 10), 10.0, (10.0, 5.0), 2.0)
    assert p.tolist() == [[0, 0, 0], [-2, -1, 2], [2, -1, 2], [2, 1, 2], [-2, 1, 2]]
    lines = frustum_lines([p])
    assert lines.shape == (4 * 3 + 5 + 1, 3) and np.isnan(lines[2]).all()


def test_a_renders_true_surface_is_drawn_from_at_most_twelve_evenly_spaced_views(monkeypatch, tmp_path):
    import harness.render.capture as capture
    import harness.render.folder as folder
    from harness.analysis import viewer

    seen = []
    monkeypatch.setattr(folder, "load_truth", lambda d, verify=True: {"views": [{"name": f"{k:03d}.png"} for k in range(120)]})
    monkeypatch.setattr(capture, "scan_points", lambda d, truth, voxel_mm: seen.append(truth["views"]) or np.ones((5, 3)))
    viewer._render_surface.cache_clear()
    assert len(viewer._render_surface(str(tmp_path), 100)[0]) == 5
    (views,) = seen
    assert len(views) == viewer.SURFACE_VIEWS and views[0]["name"] == "000.png" and views[-1]["name"] == "119.png"
    assert [int(v["name"][:3]) for v in views] == np.linspace(0, 119, 12).round().astype(int).tolist()
    viewer._render_surface.cache_clear()


def test_an_exact_model_is_drawn_on_its_truth(results):
    out, C, points, dense = results
    page = analyze(out).page
    data = page.read_text()
    views = json.loads(data.split('<script type="application/json" id="views">')[1].split("</script>")[0])
    (view,) = views  # the failed cell has no model to draw
    assert view["cell_id"] == "0000-angle45-s0-aaaa" and view["cameras"] == N_CAMERAS
    assert "truth's frame" in view["frame"]
    apexes = np.array(view["frusta"], dtype=float).T[::18][:N_CAMERAS]  # each frustum's first point
    assert np.abs(apexes - C).max() < 1e-3  # the rounding of the page's numbers (3 decimals)
    assert np.abs(np.array(view["truth_centres"], float).T - C).max() < 1e-3
    drawn = np.array(view["xyz"], float).T
    assert len(drawn) == 300 and np.abs(np.sort(drawn, 0) - np.sort(points, 0)).max() < 1e-3
    assert view["images"][0] == ["view_000.png", "../../../cache/captures/abc/images/view_000.png"]
    drawn_dense = np.array(view["dense"]["xyz"], float).T  # the dense cloud in the same frame
    assert np.abs(np.sort(drawn_dense, 0) - np.sort(dense, 0)).max() < 1e-3


def test_the_page_is_one_file_and_a_table_value_never_becomes_markup(results):
    out, *_ = results
    text = analyze(out).page.read_text()
    assert "<img src=x onerror" not in text and "&lt;img src=x onerror=alert(1)&gt;" in text
    assert 'src="figures/' not in text and "data:image/png;base64," in text  # figures embedded
    assert "https://" not in text.split("<script>", 2)[1][:200]  # no remote script
    assert 'id="cells-table"' in text and 'data-view="0"' in text


@pytest.mark.slow
def test_the_page_in_headless_chromium_loads_draws_and_sorts(results, tmp_path):
    import cv2

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("no chromium (scripts/setup installs Debian's as root)")
    out, *_ = results
    url = analyze(out).page.resolve().as_uri()
    common = [chromium, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
              "--hide-scrollbars", "--window-size=1200,8000", "--virtual-time-budget=8000"]
    run = subprocess.run(common + ["--enable-logging=stderr", "--v=0", "--dump-dom", url], capture_output=True,
                         text=True, timeout=120, check=True)
    dom, log = run.stdout, run.stderr
    assert 'data-ready="yes"' in dom and 'data-errors="0"' in dom
    assert "Uncaught" not in log and ":ERROR:CONSOLE" not in log
    top = int(dom.split('data-plot-top="')[1].split('"')[0])
    shot = tmp_path / "page.png"
    subprocess.run(common + [f"--screenshot={shot}", url], capture_output=True, timeout=120, check=True)
    page = cv2.imread(str(shot))
    canvas = page[top + 100: top + 520, 250:900]  # below the legend, left of nothing but the 3D scene
    assert canvas.size and (canvas < 200).any(axis=2).mean() > 0.002  # points and frusta drawn, not blank
    # Sorting: the cells table by its error column, descending, from the address.
    sorted_dom = subprocess.run(common + ["--dump-dom", url + "#sort=cells-table:0:desc"], capture_output=True,
                                text=True, timeout=120, check=True).stdout
    body = sorted_dom.split('id="cells-table"')[1]
    assert body.index("0001-angle90-s0-bbbb") < body.index("0000-angle45-s0-aaaa")
    assert 'aria-sort="descending"' in body
