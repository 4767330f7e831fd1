"""`sweep --dry-run`'s run-time estimate on hand-worked numbers: rates from this machine's
records where alike, the reference's otherwise, cached renders not counted, and the sources named."""

import json
import os
from pathlib import Path

import pandas as pd
import pytest
from conftest import TINY_SWEEP

from harness.cli import main
from harness.engine.estimate import (
    REFERENCE_CELL_S_PER_VIEW_MP,
    REFERENCE_RENDER_S_PER_MP,
    cell_rate,
    estimate,
    recorded,
    render_rate,
)
from harness.sweep.parser import load_sweep


def test_render_rate_takes_this_machines_alike_logs_else_the_reference():
    logs = [{"seconds": 12.0, "views": 4, "megapixels": 0.5, "rig": "clean", "subject": "cuboid", "spp": 8},
            {"seconds": 20.0, "views": 4, "megapixels": 0.5, "rig": "clean", "subject": "cuboid", "spp": 8},
            {"seconds": 99.0, "views": 1, "megapixels": 0.5, "rig": "paper", "subject": "cuboid", "spp": 8}]
    # 12 / (4 x 0.5) = 6 and 20 / 2 = 10 s per view-megapixel: the median is 8.
    assert render_rate(logs, "clean", "cuboid", 8).seconds_per_unit == 8.0
    ref = render_rate(logs, "clean", "dragonfly", 8)
    assert ref.seconds_per_unit == REFERENCE_RENDER_S_PER_MP[("clean", "dragonfly")] and "reference" in ref.source
    assert render_rate(logs, "clean", "cuboid", 64).source.startswith("the reference")  # other samples per pixel


def test_cell_rate_uses_cells_of_a_like_image_size():
    rows = [{"status": "ok", "n_views": 10, "image_width": 1000, "image_height": 1000, "seconds_cell": 30.0},
            {"status": "ok", "n_views": 10, "image_width": 100, "image_height": 100, "seconds_cell": 5.0},
            {"status": "failed", "n_views": 10, "image_width": 1000, "image_height": 1000, "seconds_cell": 1.0}]
    assert cell_rate(rows, 1.0).seconds_per_unit == 3.0  # 30 s / (10 views x 1 MP); the failed cell is left out
    assert cell_rate(rows, 0.01).seconds_per_unit == 50.0  # 5 / (10 x 0.01)
    assert cell_rate(rows, 0.2).seconds_per_unit == REFERENCE_CELL_S_PER_VIEW_MP


def test_the_reference_cell_rate_is_the_committed_clahe_tables_median():
    # The constant says where it comes from; it had stayed at the median of the table that issue
    # 31's rerun superseded (3.87 s per view-megapixel, three times the rerun's), so a 5-trial clahe
    # sweep's cells were estimated at 491 s each against about 150 run.
    table = Path(__file__).resolve().parents[2] / "docs" / "results" / "clahe-2048" / "results.csv"
    rows = pd.read_csv(table).to_dict("records")
    assert len(rows) == 24
    assert cell_rate(rows, 2048 * 1536 / 1e6).seconds_per_unit == pytest.approx(REFERENCE_CELL_S_PER_VIEW_MP, abs=0.005)


def test_the_reference_cuboid_render_rate_is_the_committed_render_logs_median():
    # It had stayed at the calibration sweep's 35.9 s a view, made on the renderer before issue
    # 31's last changes: the 5-trial angle sweep's 600 renders were estimated at 3 h against 2.
    logs = [json.loads(f.read_text()) for f in
            sorted((Path(__file__).resolve().parents[2] / "docs" / "results" / "angle-trials-2048" / "logs")
                   .glob("render-*.json"))]
    assert len(logs) >= 4 and {(r["rig"], r["subject"], r["megapixels"]) for r in logs} == {("paper", "cuboid", 3.145728)}
    rate = render_rate(logs, "paper", "cuboid", 16)
    assert "logged here" in rate.source
    assert rate.seconds_per_unit == pytest.approx(REFERENCE_RENDER_S_PER_MP[("paper", "cuboid")], rel=0.01)


def test_the_estimate_adds_renders_and_cells_and_divides_by_the_jobs(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY_SWEEP)
    sweep = load_sweep(path)  # one cell: 24 views of 320 x 240 (0.0768 MP)
    logs = [{"seconds": 9.216, "views": 24, "megapixels": 0.0768, "rig": "clean", "subject": "cuboid", "spp": 2}]
    rows = [{"status": "ok", "n_views": 24, "image_width": 320, "image_height": 240, "seconds_cell": 18.432}]
    missing = {("clean", "cuboid", 2): (24, 0.0768)}
    # renders 24 x 0.0768 x 5 s/MP = 9.216 s; the cell 24 x 0.0768 x 10 s/MP = 18.432 s; two jobs: 13.824 s.
    est = estimate(sweep, missing, 2, logs, rows)
    assert est.seconds == pytest.approx((9.216 + 18.432) / 2)
    assert "1 render task(s)" in est.lines[0] and "1 cell(s) of a like image size" in est.lines[1]
    assert estimate(sweep, {("clean", "cuboid", 2): (0, 0.0768)}, 1, logs, rows).seconds == pytest.approx(18.432)


def test_dry_run_prints_the_estimate_and_where_it_came_from(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.yaml").write_text(TINY_SWEEP)
    logs = tmp_path / "results" / "older" / "logs"
    logs.mkdir(parents=True)
    (logs / "render-0000-ab.json").write_text(json.dumps(
        {"kind": "render", "seconds": 4.608, "views": 12, "megapixels": 0.0768, "rig": "clean", "subject": "cuboid",
         "spp": 2}))
    (logs / "render-0001-cd.json").write_text("not json")  # someone else's file: skipped
    os.mkfifo(logs / "render-0002-ef.json")  # a FIFO is skipped, never read (a read would hang)
    (tmp_path / "results" / "piped").mkdir()
    os.mkfifo(tmp_path / "results" / "piped" / "results.csv")  # a table that is a FIFO: skipped too
    pd.DataFrame([{"status": "ok", "n_views": 24, "image_width": 320, "image_height": 240, "seconds_cell": 18.432,
                   "cell_id": "x", "seed": 0}]).to_csv(tmp_path / "results" / "older" / "results.csv", index=False)
    assert len(recorded(tmp_path / "results")[0]) == 1
    assert main(["sweep", "tiny.yaml", "--dry-run"]) == 0
    out = capsys.readouterr().out
    # 24 views at 5 s/MP x 0.0768 = 0.384 s each (9.2 s) and the cell's 18.4 s: 28 s.
    assert "estimated run time: about 28 s" in out
    assert "24 views of cuboid on rig clean at 0.4 s each (from 1 render task(s)" in out


def test_dry_run_says_how_many_of_the_views_the_cache_holds(tmp_path, capsys, monkeypatch):
    """The work line counts every view the sweep needs, and says how many are cached (a sweep
    sharing another's renders reads "24 of them in the cache already", not 24 to do)."""
    from harness.render.capture import render_key, view_angles
    from harness.store.layout import Layout, render_file

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.yaml").write_text(TINY_SWEEP)
    sweep = load_sweep(tmp_path / "tiny.yaml")
    c = sweep.cells[0].config
    folder = Layout(tmp_path / "out", tmp_path / "cache").render_dir(render_key(c.scene, c.capture))
    folder.mkdir(parents=True)
    angles = view_angles(c.capture)
    for a in angles[:10]:
        render_file(folder, a, ".npz").touch()
    assert main(["sweep", "tiny.yaml", "--dry-run", "--out", "out", "--cache", "cache"]) == 0
    assert f"work: {len(angles)} view renders (10 of them in the cache already)," in capsys.readouterr().out
    assert main(["sweep", "tiny.yaml", "--dry-run", "--out", "out", "--cache", "other"]) == 0
    assert f"work: {len(angles)} view renders, " in capsys.readouterr().out


def test_disk_need_on_hand_worked_numbers_counts_only_what_is_not_there(tmp_path):
    """One cell of 24 views at 320 x 240 (0.0768 MP, 1.8432 view-MP): each stage's bytes are
    its measured MB per view-megapixel times that, less what the cache and the results hold."""
    from harness.engine.estimate import DISK_MB_PER_VIEW_MP as MB
    from harness.engine.estimate import disk_need
    from harness.render.capture import sensor_view_keys
    from harness.store.layout import Layout

    path = tmp_path / "tiny.yaml"
    path.write_text(TINY_SWEEP)
    sweep = load_sweep(path)
    layout = Layout(tmp_path / "out", tmp_path / "cache")
    need = disk_need(sweep, layout, {("clean", "cuboid", 2): (24, 0.0768)})
    vmp = 24 * 0.0768
    assert need == pytest.approx({"renders": vmp * MB["renders"] * 1e6, "captures": vmp * MB["captures"] * 1e6,
                                  "preprocessed": vmp * MB["preprocessed"] * 1e6,
                                  "features": vmp * MB["features"] * 1e6, "dense": 0.0,
                                  "results": vmp * MB["results"] * 1e6})
    assert need["renders"] == pytest.approx(8.66304e6)  # 24 x 0.0768 x 4.7 MB
    # Six of the views already made after the sensor (by another capture), the renders done, the
    # cell recorded: the captures need the other 18 views, and features and results nothing.
    c = sweep.cells[0].config
    for key in sensor_view_keys(c.scene, c.capture, c.seed)[:6]:
        (layout.cache / "views" / key).mkdir(parents=True)
        (layout.cache / "views" / key / "entry.json").write_text("{}")
    (layout.cell_dir(sweep.cells[0].cell_id)).mkdir(parents=True)
    (layout.cell_dir(sweep.cells[0].cell_id) / "record.json").write_text("{}")
    need = disk_need(sweep, layout, {("clean", "cuboid", 2): (0, 0.0768)})
    assert need["renders"] == 0 and need["features"] == 0 and need["results"] == 0
    assert need["captures"] == pytest.approx(18 * 0.0768 * MB["captures"] * 1e6)
    assert need["preprocessed"] == pytest.approx(vmp * MB["preprocessed"] * 1e6)


def test_a_sweep_sharing_views_counts_each_view_once(tmp_path):
    """An angle sweep's 30-degree capture is a subset of its 15-degree one: its views add no bytes."""
    from harness.engine.estimate import DISK_MB_PER_VIEW_MP as MB
    from harness.engine.estimate import disk_need
    from harness.store.layout import Layout

    path = tmp_path / "angles.yaml"
    path.write_text(TINY_SWEEP.replace("angle_step: 15", "angle_step: [15, 30]"))
    sweep = load_sweep(path)
    need = disk_need(sweep, Layout(tmp_path / "out", tmp_path / "cache"), {})
    assert need["captures"] == pytest.approx(24 * 0.0768 * MB["captures"] * 1e6)  # 24 views, not 24 + 12
    assert need["preprocessed"] == pytest.approx(36 * 0.0768 * MB["preprocessed"] * 1e6)  # a set per cell


def test_disk_lines_say_when_the_sweep_will_not_fit(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    from harness.engine.estimate import disk_lines
    from harness.store.layout import Layout

    need = {"renders": 2e9, "captures": 1e9, "preprocessed": 0, "features": 0, "dense": 0, "results": 0.5e9}
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10e9, 7e9, 3e9))
    lines, fits = disk_lines(need, Layout(tmp_path / "out" / "x", tmp_path / "cache"))  # neither exists yet
    assert not fits and len(lines) == 2  # one file system: 3.5 GB needed there, 3 free
    assert lines[0].startswith("disk: about 3.5 GB more: the cache 3.0 GB (renders 2.0, captures 1.0), the results 0.5")
    assert f"free: 3.0 GB at {tmp_path}; SHORT by about 0.5 GB" in lines[1]
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10e9, 1e9, 9e9))
    lines, fits = disk_lines(need, Layout(tmp_path / "out", tmp_path / "cache"))
    assert fits and "SHORT" not in lines[1]


def test_a_sweep_that_will_not_fit_is_warned_and_runs(tmp_path, capsys, monkeypatch):
    """The dry run says it; a real run warns on stderr and goes on (the estimate is rough)."""
    import shutil
    from collections import namedtuple

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.yaml").write_text(TINY_SWEEP)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10e9, 10e9, 1000))
    assert main(["sweep", "tiny.yaml", "--dry-run"]) == 0
    assert "SHORT by about 0.0 GB" in capsys.readouterr().out
    from types import SimpleNamespace

    ran = []
    monkeypatch.setattr("harness.engine.schedule.run_sweep",
                        lambda *a, **k: ran.append(a) or SimpleNamespace(table=pd.DataFrame({"seed": []})))
    monkeypatch.setattr("harness.engine.schedule.summary", lambda outcome: "not run")
    assert main(["sweep", "tiny.yaml"]) == 0
    err = capsys.readouterr().err
    assert ran and "harness: warning: disk: about" in err and "SHORT by about" in err


def test_photographs_are_estimated_at_their_own_size_not_the_captures_default():
    """The dinosaur's photographs are 640 x 480 (0.3072 MP); the capture section's resolution
    (2048 x 1536 by default) describes renders only."""

    from harness.engine.estimate import cell_megapixels, source_megapixels

    sweep = load_sweep(Path(__file__).resolve().parents[2] / "sweeps" / "dino.yaml")
    by_factor = {float(s.kwargs()["factor"]): c.config for c in sweep.cells for s in c.config.preprocess
                 if s.op == "resize"}
    assert source_megapixels(by_factor[1.0]) == pytest.approx(0.3072)
    assert cell_megapixels(by_factor[0.7]) == pytest.approx(0.3072 * 0.49)
