"""Hostile input on the surfaces added since the first reliability work (targets files, meshes,
dense clouds, photographs, rigs and presets, `harness capture` and its page, `render --photos`):
each case is a clean refusal (exit 2, one line a problem, nothing written, no user file
changed) or the right result."""

import json
import math
import os
import re
import shutil
import socket
import struct
import sys
import textwrap
import urllib.error
import urllib.request
import zlib
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import snapshot

from harness.analysis.report import markdown_text
from harness.cli import main
from harness.errors import ConfigError
from harness.store.layout import spreadsheet_safe, write_csv
from harness.store.ply import read_ply
from harness.subjects.photos import exif_focal, focal_prior_problem, to_8bit, to_png
from harness.sweep.parser import load_sweep, parse_sweep

ROOT = Path(__file__).resolve().parents[1]
TARGETS = ROOT / "scenes" / "targets" / "turntable-ring.yaml"
MESH = ROOT / "scenes" / "meshes" / "cylinder.ply"


def fails(capsys, argv, code=2) -> str:
    assert main(argv) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, err
    return err


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)
    return path


def _photo_targets(folder: Path) -> Path:
    """The ring's targets as a lab enters them for photographs: every bar with its length, no placement."""
    doc = yaml.safe_load(TARGETS.read_text())
    doc["markers"] = [{"id": m["id"], "size_mm": m["size_mm"]} for m in doc["markers"]]
    for bar in doc["bars"]:
        bar["length_mm"] = 50.0
    path = folder / "lab-targets.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _png_header_bomb(path: Path, width: int, height: int) -> None:
    """A PNG whose header declares ``width`` x ``height`` pixels (a few bytes on disk)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
                     + chunk(b"IEND", b""))


# --------------------------------------------------------------------------------------------
# 4. Nothing blocks: a FIFO or a device is refused before it is opened


def test_a_fifo_as_the_sweep_file_is_refused_without_blocking(fifo, capsys):
    err = fails(capsys, ["sweep", str(fifo), "--dry-run"])
    assert "is a FIFO (named pipe)" in err and len(err.strip().splitlines()) == 1


def test_a_fifo_as_a_targets_file_is_refused(fifo, capsys):
    assert "is a FIFO" in fails(capsys, ["targets", "check", str(fifo)])
    with pytest.raises(ConfigError, match="is a FIFO"):
        load_sweep_text(fifo.parent, f"name: t\nscene: {{type: cuboid, targets: {fifo}}}\n")


def test_a_fifo_as_a_rig_or_a_preset_is_refused(fifo, capsys):
    for doc in (f"name: t\nrig: {fifo.name}\nscene: {{type: cuboid}}\n", f"name: t\nscene: {fifo}\n"):
        with pytest.raises(ConfigError, match="is a FIFO"):
            load_sweep_text(fifo.parent, doc)


def test_an_obj_whose_mtllib_is_a_fifo_is_refused_before_trimesh_opens_it(tmp_path):
    obj = tmp_path / "part.obj"
    os.mkfifo(tmp_path / "part.mtl")
    obj.write_text("mtllib part.mtl\nv -5 -5 0\nv 5 -5 0\nv 0 5 0\nv 0 0 8\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    with pytest.raises(ConfigError) as exc:
        parse_sweep({"name": "t", "scene": {"type": "mesh", "mesh": str(obj)}})
    assert "part.mtl: is a FIFO" in str(exc.value)


def test_dense_clouds_that_are_devices_fifos_empty_or_hostile_are_value_errors(tmp_path, fifo):
    with pytest.raises(ValueError, match="is a FIFO"):
        read_ply(fifo)
    with pytest.raises(ValueError, match="is a character device"):
        read_ply(Path("/dev/zero"))
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
                      b"property float y\nproperty float z\nend_header\n")
    with pytest.raises(ValueError, match="has no points"):
        read_ply(empty)
    body = np.zeros(2, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")]).tobytes()
    for comment, what in (('{"views": 5}', "views"), ('{"image_size": 7}', "image_size"),
                          ('{"views": ["a"], "image_size": [1, "x"]}', "image_size"), ('{"backend": [1]}', "backend")):
        bad = tmp_path / "bad.ply"
        bad.write_bytes(f"ply\nformat binary_little_endian 1.0\ncomment harness {comment}\nelement vertex 2\n"
                        f"property float x\nproperty float y\nproperty float z\nend_header\n".encode() + body)
        with pytest.raises(ValueError, match=f"'comment harness' {what}"):
            read_ply(bad)


def test_measure_dense_on_a_fifo_or_dev_zero_is_exit_2(tiny_render, fifo, capsys):
    model = tiny_render.path / "gt_model"
    for cloud in (str(fifo), "/dev/zero"):
        err = fails(capsys, ["measure", str(model), "--scene", str(tiny_render.path), "--dense", cloud])
        assert "not a readable point cloud" in err and ("FIFO" in err or "device" in err)


# --------------------------------------------------------------------------------------------
# 5. Bad input is exit 2 with the file and the key path, before any work


def load_sweep_text(folder: Path, text: str):
    path = folder / "s.yaml"
    path.write_text(text)
    return load_sweep(path)


@pytest.mark.parametrize("where", ["targets", "rig", "preset"])
def test_5000_deep_nesting_in_a_side_file_is_a_message_not_a_recursion_error(tmp_path, where, capsys):
    deep = tmp_path / "deep.yaml"
    deep.write_text("markers: " + "[" * 5000 + "]" * 5000 + "\n")
    doc = {"targets": f"name: t\nscene: {{type: cuboid, targets: {deep}}}\n",
           "rig": f"name: t\nrig: {deep.name}\nscene: {{type: cuboid}}\n",
           "preset": f"name: t\nscene: {deep}\n"}[where]
    (tmp_path / "s.yaml").write_text(doc)
    err = fails(capsys, ["sweep", str(tmp_path / "s.yaml"), "--dry-run"])
    assert "nested deeper than 32 levels" in err
    assert "nested deeper" in fails(capsys, ["targets", "check", str(deep)])


@pytest.mark.parametrize("field, value, fragment", [
    ("size_mm", 1e300, "markers[0].size_mm: 1e+300 is not accepted; expected a number in (0, 1000]"),
    ("at_mm", [1e300, 0.0], "markers[0].at_mm: [1e+300, 0.0] is not accepted"),
])
def test_absurd_target_numbers_are_refused_by_check_before_print_or_render(tmp_path, capsys, field, value, fragment):
    doc = yaml.safe_load(TARGETS.read_text())
    doc["markers"][0][field] = value
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc))
    assert fragment in fails(capsys, ["targets", "check", str(bad)])
    assert fragment in fails(capsys, ["targets", "print", str(bad), "--out", str(tmp_path / "sheet.pdf")])
    assert not (tmp_path / "sheet.pdf").exists()


def test_targets_print_into_a_folder_is_exit_2(tmp_path, capsys):
    (tmp_path / "sheet.pdf").mkdir()
    assert "is a folder" in fails(capsys, ["targets", "print", str(TARGETS), "--out", str(tmp_path / "sheet.pdf")])
    assert "no folder" in fails(capsys, ["targets", "print", str(TARGETS), "--out", str(tmp_path / "no" / "s.pdf")])


def test_a_decompression_bomb_in_a_photos_folder_is_refused_cleanly(tmp_path, capsys):
    photos = tmp_path / "photos"
    photos.mkdir()
    for i in range(4):
        cv2.imwrite(str(photos / f"IMG_{i}.png"), np.full((30, 40, 3), 100, np.uint8))
    _png_header_bomb(photos / "IMG_4.png", 40000, 40000)  # 1.6 Gpx declared, 100 bytes on disk
    sweep = tmp_path / "s.yaml"
    sweep.write_text(f"name: p\nscene: {{type: photos, images: {photos}, angle_step: 72, targets: {_photo_targets(tmp_path)}}}\n")
    err = fails(capsys, ["sweep", str(sweep), "--out", str(tmp_path / "out")])
    assert "IMG_4.png" in err and "decompression bomb" in err.lower()
    assert not (tmp_path / "out").exists()


def test_a_decompression_bomb_or_truncated_file_as_a_capture_frame_writes_nothing(tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "f0000.png"), np.full((30, 40, 3), 100, np.uint8))
    _png_header_bomb(frames / "f0001.png", 40000, 40000)
    err = fails(capsys, ["capture", str(frames), "--out", str(tmp_path / "out")])
    assert "f0001.png: refused as a decompression bomb" in err
    assert not (tmp_path / "out").exists()


def test_serve_on_a_port_in_use_writes_nothing(tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "f0000.png"), np.full((30, 40, 3), 100, np.uint8))
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert "cannot serve" in fails(capsys, ["capture", str(frames), "--out", str(tmp_path / "out"),
                                                "--serve", str(port)])
    assert not (tmp_path / "out").exists()


def test_render_photos_naming_a_file_is_refused_before_rendering(tmp_path, capsys):
    (tmp_path / "photos").write_text("a file")
    sweep = tmp_path / "s.yaml"
    sweep.write_text("name: r\nscene: {type: cuboid}\ncapture: {angle_step: 90, resolution: [64, 48], spp: 1}\n")
    err = fails(capsys, ["render", str(sweep), "--out", str(tmp_path / "cache"), "--photos", str(tmp_path / "photos")])
    assert "is a file" in err and not (tmp_path / "cache").exists()


# --------------------------------------------------------------------------------------------
# 2. render --photos never overwrites a user's files


@pytest.mark.slow
def test_render_photos_follows_the_folder_rule_and_never_overwrites(tmp_path, capsys, user_folder):
    sweep = tmp_path / "s.yaml"
    sweep.write_text(textwrap.dedent(f"""
        name: r
        scene: {{type: cuboid, size_mm: [24, 20, 16], targets: {TARGETS}}}
        capture: {{angle_step: 90, resolution: [96, 72], spp: 1}}
    """))
    cache = tmp_path / "cache"
    before = snapshot(user_folder)
    err = fails(capsys, ["render", str(sweep), "--out", str(cache), "--photos", str(user_folder)])
    assert "was not made by harness" in err and snapshot(user_folder) == before and not cache.exists()
    photos = tmp_path / "photos"
    assert main(["render", str(sweep), "--out", str(cache), "--photos", str(photos)]) == 0
    capsys.readouterr()
    (folder,) = [p for p in photos.iterdir() if p.is_dir() and not p.name.endswith("-truth")]
    assert (photos / f"{folder.name}-truth" / "images.txt").is_file() and (photos / f"{folder.name}-scan.ply").is_file()
    targets = photos / f"{folder.name}-targets.yaml"
    assert sorted(p.name for p in folder.iterdir()) == [f"IMG_{i:04d}.png" for i in range(1, 5)]
    targets.write_text(targets.read_text().replace("a0-3", "a0-3") + "# my calipers: 103.98 mm\n")
    (folder / "IMG_0009.png").write_bytes(b"mine")
    kept = snapshot(photos)
    err = fails(capsys, ["render", str(sweep), "--out", str(cache), "--photos", str(photos)])
    assert "never overwrites exported photographs" in err
    assert snapshot(photos) == kept  # the lab's numbers and files are untouched


# --------------------------------------------------------------------------------------------
# 3. Photographs of every bit depth reach SfM with their range; absurd EXIF is ignored


def _textured(seed=0, shape=(120, 160)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (shape[0] // 8, shape[1] // 8), dtype=np.uint8)
    return cv2.GaussianBlur(cv2.resize(small, shape[::-1], interpolation=cv2.INTER_NEAREST), (3, 3), 0)


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_16_bit_grey_photographs_read_as_their_8_bit_selves_and_give_the_same_features(tmp_path, suffix):
    from harness.options import ReconstructionOptions
    from harness.pipeline.reconstruct import extract
    from harness.pipeline.sfm_stats import database_counts

    grey8 = _textured()
    cv2.imwrite(str(tmp_path / f"a8{suffix}"), grey8)
    cv2.imwrite(str(tmp_path / f"a16{suffix}"), grey8.astype(np.uint16) * 257)  # full 16-bit range
    eight, sixteen = to_png(tmp_path / f"a8{suffix}"), to_png(tmp_path / f"a16{suffix}")
    assert sixteen.dtype == np.uint8 and sixteen.max() == grey8.max() > 200  # not clipped to white
    np.testing.assert_array_equal(sixteen, eight)
    counts = []
    for name, image in (("eight", eight), ("sixteen", sixteen)):
        folder = tmp_path / name
        folder.mkdir()
        cv2.imwrite(str(folder / "view_000.png"), image)
        cv2.imwrite(str(folder / "view_001.png"), np.roll(image, 3, axis=1))
        extract(folder / "db.db", folder, ["view_000.png", "view_001.png"], ReconstructionOptions())
        counts.append(database_counts(folder / "db.db", [(0, 1)])[1])
    assert counts[0] == counts[1] and min(counts[0]) > 20


def test_to_8bit_keeps_the_dynamic_range_of_every_depth():
    assert to_8bit(np.array([[0, 256, 65535]], np.uint16)).tolist() == [[0, 1, 255]]
    assert to_8bit(np.array([[0, 4095]], np.int32)).tolist() == [[0, 15]]  # 12 bits in 16: its high byte
    assert to_8bit(np.array([[0.0, 0.5, 1.0]], np.float32)).tolist() == [[0, 128, 255]]
    assert to_8bit(np.array([[0.0, 2.0, 4.0]])).tolist() == [[0, 128, 255]]  # beyond 1: by the maximum
    for bad in (np.array([[np.nan]]), np.array([[-1.0]]), np.array([[70000]], np.int32)):
        with pytest.raises(ValueError):
            to_8bit(bad)


@pytest.mark.parametrize("tags, why", [
    ({41989: 65535}, "outside 0.1-10 x the image diagonal"),  # 65535 mm-equivalent: 302,936 px for 160 px
    ({37386: -8.0, 41486: 250.0, 41488: 3}, "outside 0.1-10 x"),  # a negative focal length
    ({37386: (0, 0), 41486: 250.0, 41488: 3}, "is not a number"),  # 0/0
])
def test_an_absurd_exif_focal_length_is_ignored_with_a_note(tmp_path, tags, why):
    from PIL import Image

    img = Image.new("RGB", (160, 120))
    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769)
    for k, v in tags.items():
        ifd[k] = v
    img.save(tmp_path / "a.jpg", exif=exif)
    focal, note = exif_focal(tmp_path / "a.jpg", 160, 120)
    assert focal is None and why in note and "ignored" in note
    assert focal_prior_problem(200.0, 160, 120) is None  # a sane prior: 1.0x the diagonal


def test_the_photos_capture_records_an_ignored_prior_in_strict_json_and_in_the_row(tmp_path):
    from PIL import Image

    from harness.render.capture import camera_prior, camera_prior_note, make_capture
    from harness.store.layout import Layout

    photos = tmp_path / "photos"
    photos.mkdir()
    for i in range(4):
        img = Image.fromarray(_textured(i))
        exif = Image.Exif()
        exif.get_ifd(0x8769)[41989] = 65535
        img.save(photos / f"IMG_{i}.jpg", exif=exif)
    sweep = parse_sweep({"name": "p", "scene": {"type": "photos", "images": str(photos), "angle_step": 90,
                                                "targets": str(_photo_targets(tmp_path))}})
    c = sweep.cells[0].config
    cap = make_capture(Layout(tmp_path / "r", tmp_path / "c"), c.scene, c.capture, c.seed)
    data = json.loads((cap.path / "photos.json").read_text(), parse_constant=lambda x: pytest.fail(x))
    assert data["focal_px"] is None and "outside" in data["focal_note"]
    assert camera_prior(cap.path) is None and "ignored" in camera_prior_note(cap.path)


# --------------------------------------------------------------------------------------------
# 7. Nothing accepted and silently ignored or dropped


def test_an_unknown_subject_in_a_rig_is_refused(tmp_path, capsys):
    rig = tmp_path / "rig.yaml"
    rig.write_text("subjects: {cubiod: {texture: printed}}\n")
    (tmp_path / "s.yaml").write_text("name: t\nrig: rig.yaml\nscene: {type: cuboid}\n")
    err = fails(capsys, ["sweep", str(tmp_path / "s.yaml"), "--dry-run"])
    assert "subjects.cubiod: not a rendered subject's name; accepted: cuboid, dragonfly, mesh" in err


def test_a_mesh_with_a_non_finite_vertex_is_refused(tmp_path):
    ply = tmp_path / "nan.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
                   "-5 -5 0\n5 -5 0\n0 5 nan\n0 0 8\n3 0 1 2\n3 0 1 3\n")
    with pytest.raises(ConfigError, match="not finite numbers"):
        parse_sweep({"name": "t", "scene": {"type": "mesh", "mesh": str(ply)}})


def test_a_subject_module_that_exits_on_import_is_a_message(tmp_path, monkeypatch, capsys):
    (tmp_path / "exits_mod.py").write_text("import sys\nsys.exit(0)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "s.yaml").write_text("name: t\nscene: {type: 'exits_mod:Thing'}\n")
    try:
        assert "called sys.exit(0)" in fails(capsys, ["sweep", str(tmp_path / "s.yaml"), "--dry-run"])
    finally:
        sys.modules.pop("exits_mod", None)


def test_cache_clear_through_a_linked_folder_deletes_nothing_and_says_so(tmp_path, capsys):
    cache = tmp_path / "cache"
    assert main(["cache", "info", "--cache", str(cache)]) == 2  # not made yet
    capsys.readouterr()
    from harness.store.layout import claim

    claim(cache, "cache")
    elsewhere = tmp_path / "big-disk"
    (elsewhere / "x").mkdir(parents=True)
    (elsewhere / "x" / "cloud.npz").write_bytes(b"0" * 5000)
    (cache / "dense").symlink_to(elsewhere)
    err = fails(capsys, ["cache", "clear", "--kind", "dense", "--cache", str(cache)])
    assert "is a link" in err and "nothing was deleted" in err
    assert (elsewhere / "x" / "cloud.npz").stat().st_size == 5000


def test_a_mesh_file_name_with_spaces_gives_a_label_the_saved_sweep_reads_again(tmp_path):
    odd = tmp_path / "Part 1 (v2).ply"
    shutil.copy(MESH, odd)
    sweep = parse_sweep({"name": "t", "scene": [{"type": "cuboid"},
                                                {"type": "mesh", "mesh": str(odd), "targets": str(TARGETS)}]})
    assert sweep.axes[0].values == ("cuboid", "mesh-Part-1-v2")
    again = parse_sweep(sweep.document)  # what the results folder keeps, parsed as analyze would
    assert again.axes[0].values == sweep.axes[0].values
    assert [c.cell_id for c in again.cells] == [c.cell_id for c in sweep.cells]


# --------------------------------------------------------------------------------------------
# 8. Reports render no markup a results file carries; CSVs carry no formulas


HOSTILE = ["<script>alert(1)</script>", "<img src=x onerror=alert(1)>", "ok\n# Fake heading", "[x](javascript:1)"]


def test_markdown_text_is_inert():
    for text in HOSTILE:
        out = markdown_text(text)
        assert "<" not in out and "\n" not in out and not re.search(r"(?<!\\)\]\(", out)
    assert markdown_text("a | b") == "a \\| b" and markdown_text("plain 0.5") == "plain 0.5"


def test_a_report_shows_hostile_failure_reasons_as_text(tmp_path):
    from harness.analysis.report import analyze

    folder = tmp_path / "res"
    folder.mkdir()
    (folder / "sweep.yaml").write_text("name: h\nscene: {type: cuboid}\npreprocess:\n  - {op: clahe, clip_limit: [1, 2]}\n")
    rows = [{"cell_id": f"000{i}-x", "seed": 0, "status": s, "failure_stage": "" if s == "ok" else "mapping",
             "failure_reason": "" if s == "ok" else reason, "preprocess_0_clip_limit": float(i + 1),
             "mean_abs_pct_error": 0.1 if s == "ok" else math.nan, "first3_pct_inliers": 90.0,
             "first3_pct_matched": 30.0, "first3_features": 1000, "registered": 12}
            for i, (s, reason) in enumerate([("ok", ""), ("failed", " ".join(HOSTILE))])]
    pd.DataFrame(rows).to_csv(folder / "results.csv", index=False)
    report = analyze(folder).report.read_text()
    assert "<script>" not in report and "<img" not in report and not re.search(r"(?<!\\)\]\(javascript", report)
    assert "\n# Fake heading" not in report and "&lt;script&gt;" in report


def test_csvs_for_people_carry_no_spreadsheet_formulas(tmp_path):
    assert spreadsheet_safe("=HYPERLINK(\"http://x\")") == "'=HYPERLINK(\"http://x\")"
    assert [spreadsheet_safe(v) for v in ("+1+1", "-A1", "@SUM(A1)", "-0.5", "1e3", "ok", 3.0)] == \
        ["'+1+1", "'-A1", "'@SUM(A1)", "-0.5", "1e3", "ok", 3.0]
    write_csv(tmp_path / "t.csv", pd.DataFrame({"reason": ["=cmd|' /C calc'!A0", "fine"], "x": [-1.5, 2.0]}))
    back = pd.read_csv(tmp_path / "t.csv")
    assert back["reason"].tolist() == ["'=cmd|' /C calc'!A0", "fine"] and back["x"].tolist() == [-1.5, 2.0]


# --------------------------------------------------------------------------------------------
# 9. The live page answers only a loopback Host


def test_the_live_page_refuses_a_foreign_host_header():
    from harness.assistant.liveview import LiveView

    view = LiveView(0, 0.4).start()
    try:
        def get(host):
            req = urllib.request.Request(view.url + "state.json", headers={"Host": host})
            try:
                return urllib.request.urlopen(req, timeout=10).status
            except urllib.error.HTTPError as exc:
                return exc.code

        assert get(f"127.0.0.1:{view.port}") == 200 and get(f"localhost:{view.port}") == 200
        assert get(f"[::1]:{view.port}") == 200
        for host in ("evil.example", f"evil.example:{view.port}", "127.0.0.1", f"127.0.0.1:{view.port + 1}", ""):
            assert get(host) == 403, host
    finally:
        view.close()


# --------------------------------------------------------------------------------------------
# 6 and 7. A damaged capture frame is flagged in capture.csv and never kept


def test_a_truncated_frame_is_flagged_and_never_kept(tmp_path):
    frames = tmp_path / "frames"
    frames.mkdir()
    base = cv2.cvtColor(_textured(0, (240, 320)), cv2.COLOR_GRAY2BGR)
    for i in range(8):
        ok, jpg = cv2.imencode(".jpg", np.roll(base, 4 * i, axis=1), [cv2.IMWRITE_JPEG_QUALITY, 95])
        data = jpg.tobytes()
        (frames / f"f{i:04d}.jpg").write_bytes(data[: len(data) // 2] if i == 3 else data)
    assert main(["capture", str(frames), "--out", str(tmp_path / "out")]) == 0
    table = pd.read_csv(tmp_path / "out" / "capture.csv")
    row = table[table["frame"] == 3].iloc[0]
    assert row["warnings"] == "damaged_frame" and not row["kept"] and "damaged frame" in row["damage"]
    assert table[table["frame"] != 3]["warnings"].fillna("").eq("").all()
    summary = json.loads((tmp_path / "out" / "capture.json").read_text())
    assert any("frame 3: damaged frame" in w for w in summary["warnings"])
    assert 3 not in [k["frame"] for k in summary["kept"]]


def test_the_advisor_and_the_capture_read_16_bit_frames_alike(tmp_path):
    """The sweep's photographs (to_png) and OpenCV's colour read (the advisor's, the
    assistant's) give the same 8-bit pixels of a 16-bit grey photograph."""
    grey8 = _textured(3)
    cv2.imwrite(str(tmp_path / "a.png"), grey8.astype(np.uint16) * 257 + 100)
    np.testing.assert_array_equal(to_png(tmp_path / "a.png"), cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_COLOR))
