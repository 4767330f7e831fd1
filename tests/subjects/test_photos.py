"""A lab's own photographs as a subject: the folder's checks before any work, the choice of
photographs for a coarser step, EXIF focal length, and the options a render only has."""

import math

import cv2
import numpy as np
import pytest
import yaml
from conftest import snapshot

from harness.cli import main
from harness.errors import ConfigError
from harness.subjects.cuboid import CuboidOptions
from harness.subjects.photos import exif_focal_px, photo_files, scan, select
from harness.sweep.parser import parse_sweep

TARGETS = {"dictionary": "DICT_APRILTAG_36h11",
           "markers": [{"id": 0, "size_mm": 10}, {"id": 1, "size_mm": 10}, {"id": 2, "size_mm": 10}],
           "bars": [{"name": "a", "from": 0, "to": 1, "length_mm": 80.0},
                    {"name": "b", "from": 1, "to": 2, "length_mm": 80.0}],
           "reference": "a"}


def _folder(root, n=12, size=(64, 48), names="IMG_{:d}.JPG"):
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(1, n + 1):
        img = rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
        cv2.imwrite(str(root / names.format(i)), img)
    return root


def _sweep(tmp_path, scene=None, capture=None, **extra):
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(TARGETS))
    doc = {"name": "p", "scene": {"type": "photos", "images": "photos", "angle_step": 30, "targets": "t.yaml",
                                  **(scene or {})}, **extra}
    if capture is not None:
        doc["capture"] = capture
    return doc


def _problems(tmp_path, doc):
    with pytest.raises(ConfigError) as exc:
        parse_sweep(doc, "s.yaml", base=tmp_path)
    return exc.value.problems


def test_photographs_in_turntable_order_numbers_as_numbers(tmp_path):
    _folder(tmp_path / "photos")
    (tmp_path / "photos" / "notes.txt").write_text("not a photo")
    names = [p.name for p in photo_files(tmp_path / "photos")]
    assert names[:3] == ["IMG_1.JPG", "IMG_2.JPG", "IMG_3.JPG"] and names[-1] == "IMG_12.JPG"


def test_a_photos_sweep_parses_with_the_folders_step_as_default(tmp_path):
    _folder(tmp_path / "photos")
    sweep = parse_sweep(_sweep(tmp_path), "s.yaml", base=tmp_path)
    c = sweep.cells[0].config
    assert c.capture.angle_step == 30.0 and c.scene.images == str((tmp_path / "photos").resolve())
    assert sweep.document["scene"]["targets"]["bars"][0]["length_mm"] == 80.0  # carried inline
    sweep = parse_sweep(_sweep(tmp_path, capture={"angle_step": [30, 60, 90]}), "s.yaml", base=tmp_path)
    assert [c.config.capture.n_views for c in sweep.cells] == [12, 6, 4]


def test_a_coarser_step_takes_every_kth_photograph(tmp_path):
    files = photo_files(_folder(tmp_path / "photos"))
    chosen = select(files, 30.0, 90.0)
    assert [a for a, _ in chosen] == [0.0, 90.0, 180.0, 270.0]
    assert [f.name for _, f in chosen] == ["IMG_1.JPG", "IMG_4.JPG", "IMG_7.JPG", "IMG_10.JPG"]


@pytest.mark.parametrize("setup, doc_change, fragment", [
    (lambda p: None, {"scene": {"images": "nowhere"}}, "scene.images: "),
    (lambda p: (p / "IMG_5.JPG").write_bytes(b"\xff\xd8 not a jpeg"), {}, "IMG_5.JPG: not a readable image"),
    (lambda p: cv2.imwrite(str(p / "IMG_7.JPG"), np.zeros((40, 50, 3), np.uint8)), {},
     "IMG_7.JPG: 50 x 40 px, but 11 of the photographs are 64 x 48"),
    (lambda p: [f.unlink() for f in sorted(p.iterdir())[:2]], {},
     "10 photographs, but one revolution at 30 degrees is 12"),
    # Without the folder's step the folder is a set as it comes: a capture step has nothing to step by.
    (lambda p: None, {"scene": {"angle_step": None}, "capture": {"angle_step": 30}},
     "capture.angle_step: a folder without angle_step or angles is a set as it comes"),
    (lambda p: None, {"capture": {"angle_step": 45}}, "45 degrees is not a multiple of the folder's 30-degree step"),
    (lambda p: None, {"capture": {"resolution": [640, 480]}},
     "capture.resolution: photographs are not rendered; only angle_step applies"),
    (lambda p: None, {"capture": {"noise": 0.1}}, "capture.noise: photographs are not rendered"),
    (lambda p: None, {"scene": {"texture_seed": 3}}, "scene.texture_seed: photographs are not rendered"),
    (lambda p: None, {"scene": {"targets": None}}, "scene.targets: missing; photographs have no lengths of their own"),
])
def test_a_bad_folder_or_a_render_option_is_exit_2_naming_it(tmp_path, setup, doc_change, fragment):
    photos = _folder(tmp_path / "photos")
    setup(photos)
    doc = _sweep(tmp_path, scene=doc_change.get("scene"), capture=doc_change.get("capture"))
    doc["scene"] = {k: v for k, v in doc["scene"].items() if v is not None}
    problems = _problems(tmp_path, doc)
    assert any(fragment in p for p in problems), problems


def test_too_few_photographs_and_a_bar_without_its_length(tmp_path):
    _folder(tmp_path / "photos", n=2)
    assert any("2 photograph(s)" in p and "at least 3" in p for p in _problems(tmp_path, _sweep(tmp_path)))
    _folder(tmp_path / "photos", n=12)
    doc = _sweep(tmp_path)
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(dict(TARGETS, bars=[{"name": "a", "from": 0, "to": 1},
                                                                         TARGETS["bars"][1]])))
    with pytest.raises(ConfigError) as exc:
        parse_sweep(doc, "s.yaml", base=tmp_path)
    assert any("bar a: no length_mm; on photographs every bar needs the calipers' number" in p
               for p in exc.value.problems)


def test_the_command_refuses_a_bad_folder_before_writing_anything(tmp_path, capsys):
    photos = _folder(tmp_path / "photos")
    (photos / "IMG_3.JPG").write_bytes(b"garbage")
    doc = _sweep(tmp_path)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(doc))
    before = snapshot(tmp_path)
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--cache",
                 str(tmp_path / "cache")]) == 2
    assert "IMG_3.JPG: not a readable image" in capsys.readouterr().err
    assert snapshot(tmp_path) == before


def test_photographs_cannot_be_one_of_a_list_of_scenes(tmp_path):
    _folder(tmp_path / "photos")
    doc = _sweep(tmp_path)
    doc["scene"] = [doc["scene"], {"type": "cuboid"}]
    assert any("photographs cannot be one of a list of scenes" in p for p in _problems(tmp_path, doc))


def test_exif_focal_length_becomes_pixels(tmp_path):
    from PIL import Image

    img = Image.new("RGB", (400, 300))
    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769)
    ifd[41989] = 35  # FocalLengthIn35mmFilm
    img.save(tmp_path / "a.jpg", exif=exif)
    assert exif_focal_px(tmp_path / "a.jpg", 400, 300) == pytest.approx(35 * 500 / math.hypot(36, 24))
    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769)
    ifd[37386], ifd[41486], ifd[41488] = 8.0, 250.0, 3  # 8 mm lens, 250 pixels per cm
    img.save(tmp_path / "b.jpg", exif=exif)
    assert exif_focal_px(tmp_path / "b.jpg", 400, 300) == pytest.approx(8.0 * 25.0)
    Image.new("RGB", (40, 30)).save(tmp_path / "c.png")
    assert exif_focal_px(tmp_path / "c.png", 40, 30) is None


def test_the_camera_prior_string_per_model():
    from harness.pipeline.reconstruct import camera_params

    assert camera_params("SIMPLE_RADIAL", 400, 300, 512.5) == "512.5,200,150,0"
    assert camera_params("OPENCV", 400, 300, 512.5) == "512.5,512.5,200,150,0,0,0,0"


def test_a_scan_of_a_good_folder_has_no_problems(tmp_path):
    files, size, problems = scan(str(_folder(tmp_path / "photos")), 30.0)
    assert len(files) == 12 and size == (64, 48) and problems == []


def test_cell_ids_follow_the_photographs_content_not_their_folder(tmp_path):
    """The same photographs (and targets) in two folders give the same cells; one changed
    photograph gives new ones; a rendered scene's ids are those of its options alone."""
    import shutil

    ids = {}
    for where in ("a", "b"):
        _folder(tmp_path / where / "photos")
        ids[where] = [c.cell_id for c in parse_sweep(_sweep(tmp_path / where), "s.yaml", base=tmp_path / where).cells]
    assert ids["a"] == ids["b"]
    shutil.copy(tmp_path / "a" / "photos" / "IMG_2.JPG", tmp_path / "b" / "photos" / "IMG_1.JPG")
    changed = [c.cell_id for c in parse_sweep(_sweep(tmp_path / "b"), "s.yaml", base=tmp_path / "b").cells]
    assert changed != ids["a"]
    from harness.options import config_hash, stable_hash

    cuboid = parse_sweep({"name": "c", "scene": {"type": "cuboid"}}, "s.yaml", base=tmp_path).cells[0].config
    assert config_hash(cuboid) == stable_hash(cuboid)  # no file named: hashed as before


def test_a_ground_truth_counts_by_its_files(tmp_path):
    from harness.subjects.photos import PhotosOptions, TruthSource

    for where in ("a", "b"):
        _folder(tmp_path / where / "photos")
        (tmp_path / where / "truth").mkdir()
        (tmp_path / where / "truth" / "cameras.txt").write_text("# cameras\n")
    a, b = (PhotosOptions(images=str(tmp_path / w / "photos"),
                          truth=TruthSource(str(tmp_path / w / "truth"))).content_keys() for w in "ab")
    assert a == b and a["truth"]["model"][0][0] == "cameras.txt" and len(a["images"]) == 12
    (tmp_path / "b" / "truth" / "cameras.txt").write_text("# other cameras\n")
    b = PhotosOptions(images=str(tmp_path / "b" / "photos"), truth=TruthSource(str(tmp_path / "b" / "truth")))
    assert b.content_keys()["truth"] != a["truth"] and b.content_keys()["images"] == a["images"]
    assert PhotosOptions(images=str(tmp_path / "gone")).content_keys() == {}  # refused elsewhere


def test_new_options_leave_old_keys_alone():
    """targets (default None) and target_gate_px (default 2.0) stay out of every hash and repr, so
    caches and results made before them keep their keys."""
    from harness.options import MeasurementOptions, to_jsonable

    assert "targets" not in to_jsonable(CuboidOptions()) and "targets" not in repr(CuboidOptions())
    assert to_jsonable(MeasurementOptions()) == {"reference": None}
    assert to_jsonable(MeasurementOptions(target_gate_px=3.0))["target_gate_px"] == 3.0


def test_a_truncated_photograph_is_refused_at_the_front_door(tmp_path, capsys):
    """Its header reads, so the cheap check every worker repeats passes; the commands decode every
    byte once before any work and refuse it, naming the file."""
    photos = _folder(tmp_path / "photos", size=(320, 240))
    data = (photos / "IMG_4.JPG").read_bytes()
    (photos / "IMG_4.JPG").write_bytes(data[: len(data) // 2])
    doc = _sweep(tmp_path)
    parse_sweep(doc, "s.yaml", base=tmp_path)  # the header is fine
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(doc))
    before = snapshot(tmp_path)
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--cache",
                 str(tmp_path / "cache"), "--dry-run"]) == 2
    assert "IMG_4.JPG: not a complete image" in capsys.readouterr().err
    assert snapshot(tmp_path) == before
