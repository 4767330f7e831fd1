"""The physical rig (issue 13): lens optics, OpenCV distortion, motion blur, soft boxes, rough
plastic, the 3D-printed surface and the ``rig:`` presets, each with a known answer on a tiny
image or a hand-worked number."""

import dataclasses
import math

import numpy as np
import pycolmap
import pytest
import yaml

from harness.errors import ConfigError
from harness.geometry import Camera, distort, project, undistort
from harness.options import CaptureOptions, config_hash
from harness.pipeline.measure import Truth, measure_reconstruction
from harness.render.capture import make_capture, render_key
from harness.render.rig import Renderer, plastic, softboxes
from harness.subjects import subject_for
from harness.subjects.cuboid import CuboidOptions
from harness.subjects.textures import printed, printed_normals
from harness.sweep.parser import load_sweep, parse_sweep

TINY = CaptureOptions(resolution=(96, 72), spp=4, noise=0.0, full_well=0.0)


def _render(capture=TINY, scene=None, angle=20.0):
    renderer = Renderer(subject_for(scene or CuboidOptions()), capture)
    try:
        return renderer.render(angle)
    finally:
        renderer.close()


def _sharpness(rgb):
    g = rgb[..., 1].astype(np.float64)
    return float(np.mean(np.diff(g, axis=0) ** 2) + np.mean(np.diff(g, axis=1) ** 2))


# -- lens -------------------------------------------------------------------------------------


def test_the_field_of_view_and_aperture_follow_from_the_optics():
    c = CaptureOptions(focal_length_mm=12.0, sensor_width_mm=7.07, f_number=8.0)
    assert c.fov_x_deg == pytest.approx(2 * math.degrees(math.atan(7.07 / 24.0)))  # 32.83 degrees
    assert c.aperture_radius_mm == pytest.approx(0.75)  # 12 mm / f/8 = 1.5 mm pupil
    assert CaptureOptions(fov_deg=40.0).fov_x_deg == 40.0 and CaptureOptions(aperture_mm=2.0).aperture_radius_mm == 2.0
    # The focal length in pixels is the sensor's: f_px = f_mm x width_px / sensor_width_mm.
    from harness.render.rig import intrinsics

    cam = intrinsics(dataclasses.replace(c, resolution=(2048, 1536)))
    assert cam.f == pytest.approx(12.0 * 2048 / 7.07)


@pytest.mark.slow
def test_depth_of_field_follows_the_f_number():
    lens = dict(focal_length_mm=12.0, sensor_width_mm=7.07, focus_mm=120.0)  # focused well in front
    sharp = _sharpness(_render(dataclasses.replace(TINY, spp=16, **lens))[0])
    f2 = _sharpness(_render(dataclasses.replace(TINY, spp=16, f_number=2.0, **lens))[0])
    f16 = _sharpness(_render(dataclasses.replace(TINY, spp=16, f_number=16.0, **lens))[0])
    assert f2 < 0.6 * sharp  # a wide aperture blurs what is out of focus
    assert f2 < f16 < sharp * 1.05  # stopping down brings it back towards the pinhole


def test_the_lens_is_set_one_way():
    doc = {"name": "l", "scene": {"type": "cuboid"}}
    for capture, fragment in (({"fov_deg": 40, "focal_length_mm": 12}, "capture.fov_deg"),
                              ({"aperture_mm": 1, "f_number": 4, "focal_length_mm": 12}, "capture.aperture_mm"),
                              ({"f_number": 4}, "needs the lens's focal_length_mm")):
        with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")):
            parse_sweep({**doc, "capture": capture})
    ok = parse_sweep({**doc, "capture": {"focal_length_mm": None, "fov_deg": 40}})
    assert ok.cells[0].config.capture.fov_x_deg == 40


def test_a_rig_without_light_is_refused():
    doc = {"name": "l", "scene": {"type": "cuboid"}}
    with pytest.raises(ConfigError, match=r"without light \(1 of 2 cells"):
        parse_sweep({**doc, "capture": {"lamp": [0, 1]}})
    assert parse_sweep({**doc, "capture": {"lamp": 0, "softboxes": 0.5}}).cells[0].config.capture.lamp == 0


# -- distortion -------------------------------------------------------------------------------


def test_opencv_distortion_hand_worked_and_inverted():
    # x = 0.1, y = 0.2: r^2 = 0.05; radial 1 + 0.2 (0.05) + 0.1 (0.0025) = 1.01025;
    # tangential x: 2 p1 x y + p2 (r^2 + 2 x^2) = 2 (0.01)(0.02) + 0.02 (0.07) = 0.0018
    #            y: p1 (r^2 + 2 y^2) + 2 p2 x y = 0.01 (0.13) + 2 (0.02)(0.02) = 0.0021
    out = distort(np.array([[0.1, 0.2]]), 0.2, 0.1, 0.01, 0.02)
    np.testing.assert_allclose(out, [[0.1 * 1.01025 + 0.0018, 0.2 * 1.01025 + 0.0021]], rtol=1e-12)
    xy = np.random.default_rng(0).uniform(-0.35, 0.35, (200, 2))
    for k in ((-0.06, 0.01, 0.0005, -0.0003), (0.1, -0.05, -0.002, 0.001), (0.2, 0.0, 0.0, 0.0)):
        np.testing.assert_allclose(undistort(distort(xy, *k), *k), xy, atol=1e-10)


def test_the_camera_is_colmaps_simple_radial_or_opencv():
    assert Camera(100, 80, 90.0, 50.0, 40.0, 0.1).colmap() == ("SIMPLE_RADIAL", [90.0, 50.0, 40.0, 0.1])
    model, params = Camera(100, 80, 90.0, 50.0, 40.0, 0.1, 0.02, 0.001, -0.002).colmap()
    assert model == "OPENCV" and params == [90.0, 90.0, 50.0, 40.0, 0.1, 0.02, 0.001, -0.002]
    # The harness projects as COLMAP does.
    cam = Camera(100, 80, 90.0, 50.0, 40.0, 0.1, 0.02, 0.001, -0.002)
    colmap_cam = pycolmap.Camera(model=model, width=100, height=80, params=params)
    X = np.array([[0.1, -0.2, 1.0], [0.3, 0.25, 1.2]])
    uv, _ = project(cam, np.eye(3), np.zeros(3), X)
    np.testing.assert_allclose(colmap_cam.img_from_cam(X), uv, atol=1e-9)


def test_opencv_distortion_ground_truth_stays_exact(cache_layout, tiny_scene, tiny_capture, tiny_render):
    lens = dataclasses.replace(tiny_capture, k1=-0.06, k2=0.01, p1=0.0005, p2=-0.0003)
    cap = make_capture(cache_layout, tiny_scene, lens, seed=0)
    assert cap.rendered == 0  # distortion resamples the cached pinhole render
    rec = pycolmap.Reconstruction(str(cap.path / "gt_model"))
    assert rec.cameras[1].model.name == "OPENCV"
    np.testing.assert_allclose(rec.cameras[1].params[4:], [-0.06, 0.01, 0.0005, -0.0003])
    row = measure_reconstruction(rec, Truth(cap.path))
    assert row["mean_abs_pct_error"] < 0.05


# -- motion blur ------------------------------------------------------------------------------


@pytest.mark.slow
def test_motion_blur_sub_frames_span_the_exposure():
    renderer = Renderer(subject_for(CuboidOptions()), dataclasses.replace(TINY, spp=16, shutter_s=0.1, turntable_dps=20.0))
    try:
        frames = renderer.exposure_frames(40.0)
        # 2 degrees turned: the disc's rim (radius r) moves f r (2 pi / 180) / (d - r) pixels.
        cam_f, r, d = 0.5 * 96 / math.tan(math.radians(15)), renderer._radius, 230.0
        moved = cam_f * r * math.radians(2.0) / (d - r)
        assert len(frames) == min(16, math.ceil(moved / 0.5))
        angles = [a for a, _ in frames]
        assert sum(n for _, n in frames) == 16
        assert np.mean(angles) == pytest.approx(40.0) and max(angles) - min(angles) < 2.0
        assert min(angles) > 39.0 and max(angles) < 41.0
        assert Renderer.exposure_frames.__get__(renderer)(40.0) == frames
    finally:
        renderer.close()
    still = Renderer(subject_for(CuboidOptions()), dataclasses.replace(TINY, shutter_s=0.1))
    assert still.exposure_frames(40.0) == [(40.0, 4)]  # the table stands still: no blur
    still.close()


@pytest.mark.slow
def test_motion_blur_smears_along_the_turn_and_is_reproducible():
    base = dataclasses.replace(TINY, resolution=(160, 120), spp=16)
    blurred = dataclasses.replace(base, shutter_s=0.5, turntable_dps=12.0)  # 6 degrees
    a, pos, _ = _render(blurred)
    b, _, _ = _render(blurred)
    still, pos0, _ = _render(base)
    assert np.array_equal(a, b)
    assert np.array_equal(pos, pos0)  # the ground truth is the mid-exposure pose
    gx = lambda img: float(np.mean(np.diff(img[..., 1], axis=1) ** 2))  # noqa: E731  (horizontal: the turn)
    gy = lambda img: float(np.mean(np.diff(img[..., 1], axis=0) ** 2))  # noqa: E731
    assert gx(a) < 0.7 * gx(still)
    assert gx(a) / gx(still) < gy(a) / gy(still)  # more across the turn than along the axis


# -- lights and materials ---------------------------------------------------------------------


def test_soft_boxes_stand_inside_the_walls_and_light_like_the_lamp():
    boxes = softboxes(np.array([0.0, 0.0, 15.0]), 120.0, 1.0)
    assert set(boxes) == {"softbox_left", "softbox_right"}
    left, right = boxes["softbox_left"]["matrix"], boxes["softbox_right"]["matrix"]
    assert left[0, 3] == pytest.approx(-0.8 * 120.0) and right[0, 3] == pytest.approx(0.8 * 120.0)
    for m in (left, right):
        to_target = np.array([0.0, 0.0, 15.0]) - m[:3, 3]
        assert np.dot(m[:3, 2], to_target / np.linalg.norm(to_target)) == pytest.approx(1.0)  # faces it
        # radiance x solid angle (side^2 / r^2) = the lamp's irradiance, 2.5
        side, r = 2 * np.linalg.norm(m[:3, 0]), np.linalg.norm(to_target)
        assert boxes["softbox_left"]["radiance"] * side ** 2 / r ** 2 == pytest.approx(2.5)


@pytest.mark.slow
def test_soft_boxes_light_their_sides_and_their_shading_turns_with_the_subject():
    lit = dataclasses.replace(TINY, lamp=0.0, softboxes=1.0)
    renderer = Renderer(subject_for(CuboidOptions()), lit)
    try:
        assert renderer.lights() == ("softbox_left", "softbox_right")
        mi = renderer.mi
        only_left = np.array(mi.render(mi.load_dict(renderer.scene_dict(0.0, (), ("softbox_left",))), spp=4, seed=1))
        # The left box lights the backdrop on its side of the image more than the other side.
        h, w = only_left.shape[:2]
        assert only_left[: h // 4, : w // 3].mean() > 1.3 * only_left[: h // 4, -w // 3:].mean()
    finally:
        renderer.close()
    a0, _, _ = _render(lit, angle=20.0)
    a, _, _ = _render(lit, angle=20.0)
    assert np.array_equal(a, a0)  # the render of every light together is reproducible

    # The face towards the camera (-y) at two angles, lit by the lamp at the lens and by the soft
    # boxes fixed on the rig: the ratio of the two changes as the face turns between the boxes.
    def face_mean(capture, angle):
        rgb, _, labels = _render(capture, angle=angle)
        return float(rgb[labels == subject_for(CuboidOptions()).part_ids()["-y"]].mean())

    ratio = [face_mean(lit, angle) / face_mean(TINY, angle) for angle in (20.0, 60.0)]
    assert abs(ratio[1] / ratio[0] - 1) > 0.1


def test_plastic_coats_every_diffuse_of_the_subject():
    tex = {"type": "bitmap", "filename": "x"}
    nested = {"type": "normalmap", "normalmap": {}, "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": tex}}}
    out = plastic(nested, 0.3)
    inner = out["bsdf"]["bsdf"]
    assert inner == {"type": "roughplastic", "distribution": "ggx", "alpha": 0.3, "int_ior": 1.49,
                     "diffuse_reflectance": tex}
    assert out["type"] == "normalmap" and out["bsdf"]["type"] == "twosided"
    assert plastic({"type": "conductor"}, 0.3) == {"type": "conductor"}


@pytest.mark.slow
def test_plastic_shows_a_highlight_and_keeps_the_ground_truth():
    flat = CuboidOptions(texture="plain")
    level = dataclasses.replace(TINY, spp=8, elevation_deg=0.0)  # the -y face looks at the lens at angle 0
    matte, pos, labels = _render(level, flat, angle=0.0)
    gloss, pos_g, labels_g = _render(level, dataclasses.replace(flat, material="plastic", roughness=0.1), angle=0.0)
    assert np.array_equal(pos, pos_g) and np.array_equal(labels, labels_g)  # the labels pass is diffuse
    face = labels == subject_for(flat).part_ids()["-y"]
    ratio = gloss[face].max(axis=-1) / matte[face].max(axis=-1)
    assert ratio.max() > 1.5  # a specular highlight the Lambertian face lacks
    turned, _, labels_t = _render(level, dataclasses.replace(flat, material="plastic", roughness=0.1), angle=30.0)
    face_t = labels_t == subject_for(flat).part_ids()["-y"]
    assert (turned[face_t].max(axis=-1) / gloss[face].max()).max() < 0.8  # turned away, it is gone


# -- the printed surface ----------------------------------------------------------------------


def test_printed_layer_lines_have_the_layer_pitch():
    px_per_mm, layer = 20.0, 0.2
    n = printed_normals((400, 300), px_per_mm, layer, np.random.default_rng(0))
    v = n * 2 - 1
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1.0, atol=1e-6)
    assert np.ptp(v[..., 0]) < 1e-6 and np.ptp(v[:, :, 1], axis=1).max() < 1e-6  # lines along the rows
    spectrum = np.abs(np.fft.rfft(v[:, 0, 1] - v[:, 0, 1].mean()))
    cycles = np.argmax(spectrum) / 400 * px_per_mm  # per mm
    assert cycles == pytest.approx(1 / layer, rel=0.1)  # 5 lines a millimetre, give or take the wobble
    tilt = math.degrees(math.atan(0.15 * math.pi))
    assert math.degrees(np.arccos(v[..., 2].min())) == pytest.approx(tilt, abs=1.0)
    top = printed_normals((200, 200), px_per_mm, layer, np.random.default_rng(0), raster=True) * 2 - 1
    np.testing.assert_allclose(top[..., 0], top[..., 1])  # infill lines across the diagonal
    assert np.allclose(printed_normals((50, 50), px_per_mm, layer, np.random.default_rng(4)),
                       printed_normals((50, 50), px_per_mm, layer, np.random.default_rng(4)))


def test_printed_albedo_is_one_colour_with_faint_defects():
    p = printed((600, 600), 20.0, 0.2, np.random.default_rng(1))
    assert 0.48 < np.median(p) < 0.52
    assert np.mean(np.abs(p - 0.5) < 0.03) > 0.95  # nearly all of it the filament's colour
    assert np.abs(p - 0.5).max() > 0.1  # and a few blobs


@pytest.mark.slow
def test_a_printed_cuboid_renders_plain_with_lines_and_keeps_its_geometry():
    printed_scene = CuboidOptions(texture="printed")
    speckle = _render(dataclasses.replace(TINY, resolution=(160, 120)))[0]
    rgb, pos, labels = _render(dataclasses.replace(TINY, resolution=(160, 120)), printed_scene)
    _, pos0, labels0 = _render(dataclasses.replace(TINY, resolution=(160, 120)))
    assert np.array_equal(pos, pos0) and np.array_equal(labels, labels0)
    side = labels == subject_for(printed_scene).part_ids()["-y"]
    assert rgb[side].std() < 0.5 * speckle[side].std()  # plain next to the speckle


# -- rig presets ------------------------------------------------------------------------------


def test_without_a_rig_a_sweep_is_clean_and_keeps_its_keys():
    plain = load_sweep("sweeps/quick.yaml")
    clean = load_sweep("sweeps/quick.yaml", ["rig=clean"])
    assert [config_hash(c.config) for c in plain.cells] == [config_hash(c.config) for c in clean.cells]
    assert all(c.config.rig == "clean" for c in plain.cells)
    assert "rig" not in plain.cells[0].config.to_dict()  # left out of every hash as clean


def test_the_paper_rig_layers_under_the_sweep_and_over_the_scene_file():
    doc = {"name": "p", "rig": "paper", "scene": {"preset": "scenes/cuboid-paper.yaml", "albedo": 0.7},
           "capture": {"resolution": [640, 480], "jpeg_quality": 75}}
    sweep = parse_sweep(doc)
    c = sweep.cells[0].config
    assert c.rig == "paper"
    assert c.capture.jpeg_quality == 75 and c.capture.resolution == (640, 480)  # the sweep's own
    assert c.capture.bayer and c.capture.focal_length_mm == 12.0 and c.capture.softboxes > 0  # the rig's
    assert c.scene.texture == "printed"  # the rig's, over the scene file's speckle
    assert c.scene.albedo == 0.7 and c.scene.material == "plastic"
    assert dict(sweep.document)["rig"] == "paper" and sweep.document["capture"]["bayer"] is True
    again = parse_sweep(sweep.document)  # the saved sweep stands on its own
    assert config_hash(again.cells[0].config) == config_hash(c)
    dragonfly = parse_sweep({**doc, "scene": "scenes/dragonfly-paper.yaml"}).cells[0].config
    assert dragonfly.scene.material == "plastic" and dragonfly.scene.texture == "speckle"  # no cuboid keys
    assert render_key(c.scene, c.capture) != render_key(CuboidOptions(albedo=0.7), CaptureOptions(resolution=(640, 480)))


def test_every_shipped_rig_parses_and_bad_rigs_are_refused(tmp_path):
    for rig in ("clean", "paper"):
        parse_sweep({"name": "r", "rig": rig, "scene": {"type": "cuboid"}})
    doc = {"name": "r", "scene": {"type": "cuboid"}}
    with pytest.raises(ConfigError, match="shipped rigs: clean, paper"):
        parse_sweep({**doc, "rig": "nowhere"})
    with pytest.raises(ConfigError, match="cannot be swept"):
        parse_sweep({**doc, "rig": ["clean", "paper"]})
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump({"scene": {"texture": "plain"}, "lens": 3}))
    with pytest.raises(ConfigError) as err:
        parse_sweep({**doc, "rig": "mine.yaml"}, base=tmp_path)
    text = "\n".join(err.value.problems)
    assert "unknown key 'lens'" in text and "subjects: {<type>: {texture: ...}}" in text
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump({"capture": {"jpeg_quality": 500}}))
    with pytest.raises(ConfigError, match=r"capture\.jpeg_quality: 500 is not accepted.*set in rig"):
        parse_sweep({**doc, "rig": "mine.yaml"}, base=tmp_path)
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump({"capture": {"lamp": 0.5}, "subjects": {"cuboid": {"albedo": 0.3}}}))
    mine = parse_sweep({**doc, "rig": "mine.yaml"}, base=tmp_path).cells[0].config
    assert mine.capture.lamp == 0.5 and mine.scene.albedo == 0.3 and mine.rig.endswith("mine.yaml")


def test_photographs_take_no_rig(tmp_path):
    folder = tmp_path / "photos"
    folder.mkdir()
    with pytest.raises(ConfigError, match="a rig describes a rendered set-up"):
        parse_sweep({"name": "r", "rig": "paper", "scene": {"type": "photos", "images": str(folder), "angle_step": 10}})
