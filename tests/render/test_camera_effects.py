"""Camera effects of the sensor model (harness.render.sensor.sensor), each on a tiny image with a known
answer, and the keys of captures made before they existed."""

import dataclasses
import math

import numpy as np
import pytest

from harness.geometry import Camera
from harness.options import CaptureOptions
from harness.render.capture import capture_key, render_key
from harness.render.sensor import bayer_demosaic, jpeg, magnify, sensor, vignetting_gain
from harness.subjects.cuboid import CuboidOptions

CAM = Camera(f=100.0, cx=40.0, cy=30.0, width=80, height=60)
CLEAN = CaptureOptions(resolution=(80, 60), noise=0.0, full_well=0.0)


def _run(radiance, **effects):
    capture = dataclasses.replace(CLEAN, **effects)
    return sensor(radiance, capture, np.random.default_rng(0), CAM, np.random.default_rng(1))


def test_every_effect_off_is_the_sensor_model_as_it_was():
    rng = np.random.default_rng(3)
    radiance = rng.uniform(0, 1.2, (60, 80, 3)).astype(np.float32)
    capture = CaptureOptions(resolution=(80, 60))  # with shot and read noise
    a = sensor(radiance, capture, np.random.default_rng(7))
    b = sensor(radiance, capture, np.random.default_rng(7), CAM, np.random.default_rng(8))
    assert np.array_equal(a, b)


def test_natural_vignetting_is_cos4_and_the_lens_term_is_quadratic():
    g = vignetting_gain(CAM, True, 0.0)
    assert g[30, 40] == pytest.approx(math.cos(math.atan(math.hypot(0.5, 0.5) / 100)) ** 4, rel=1e-12)
    corner = math.hypot(39.5, 29.5)
    assert g[0, 0] == pytest.approx(math.cos(math.atan(corner / 100)) ** 4, rel=1e-12)
    lens = vignetting_gain(CAM, False, 0.4)
    assert lens[0, 0] == pytest.approx(1 - 0.4 * corner ** 2 / 50 ** 2, rel=1e-12)  # r_corner = 50 px
    both = vignetting_gain(CAM, True, 0.4)
    np.testing.assert_allclose(both, g * lens)
    image = _run(np.full((60, 80, 3), 0.5, np.float32), cos4_falloff=True, vignetting=0.4)
    assert image[30, 40, 1] > image[0, 0, 1] + 40  # the corners darken


def test_lateral_chromatic_aberration_moves_red_out_and_blue_in():
    radiance = np.zeros((60, 80, 3), np.float32)
    radiance[28:33, 68:73] = 1.0  # a white square 30 px right of the principal point (x = 39.5 in cv2)
    c = 0.01
    image = _run(radiance, chromatic_aberration=c).astype(float) / 255
    linear = np.where(image <= 0.04045, image / 12.92, ((image + 0.055) / 1.055) ** 2.4)  # undo sRGB

    def centroid_x(ch):
        w = linear[..., ch]
        return float((w.sum(0) * np.arange(80)).sum() / w.sum())

    g = centroid_x(1)
    assert g == pytest.approx(70.0, abs=0.01)  # green is the geometry
    assert centroid_x(0) - g == pytest.approx((70.0 - 39.5) * c, abs=0.05)
    assert centroid_x(2) - g == pytest.approx(-(70.0 - 39.5) * c, abs=0.05)
    assert magnify(radiance[..., 0], CAM, 1.0) == pytest.approx(radiance[..., 0])


def test_a_bayer_sensor_keeps_flat_colours_and_fringes_at_an_edge():
    flat = np.ones((8, 8, 3)) * np.array([0.2, 0.5, 0.8])
    np.testing.assert_allclose(bayer_demosaic(flat), flat, atol=1 / 65535)
    edge = np.zeros((16, 16, 3))
    edge[:, 7:] = 1.0  # a grey step: every pixel is grey before the filter
    out = bayer_demosaic(edge)
    spread = out.max(axis=-1) - out.min(axis=-1)
    assert spread[:, :5].max() < 1e-6 and spread[:, 10:].max() < 1e-6  # flat areas stay grey
    assert spread[:, 5:9].max() > 0.1  # colour fringes at the edge, as demosaicing makes


def test_jpeg_loses_more_at_a_lower_quality_and_is_deterministic():
    rng = np.random.default_rng(0)
    image = np.clip(rng.normal(128, 40, (64, 64, 3)), 0, 255).astype(np.uint8)
    high, low = jpeg(image, 95), jpeg(image, 10)
    err = lambda a: float(np.abs(a.astype(int) - image.astype(int)).mean())  # noqa: E731
    assert 0 < err(high) < err(low)
    assert np.array_equal(low, jpeg(image, 10))
    via_sensor = _run(np.full((60, 80, 3), 0.3, np.float32), jpeg_quality=10)
    assert via_sensor.dtype == np.uint8 and via_sensor.shape == (60, 80, 3)


def test_exposure_and_white_balance_drift_are_seeded_and_bounded():
    radiance = np.full((60, 80, 3), 0.2, np.float32)
    gains = []
    for seed in range(40):
        capture = dataclasses.replace(CLEAN, exposure_drift=0.2, white_balance_drift=0.1)
        img = sensor(radiance, capture, np.random.default_rng(0), CAM, np.random.default_rng(seed))
        again = sensor(radiance, capture, np.random.default_rng(0), CAM, np.random.default_rng(seed))
        assert np.array_equal(img, again)
        gains.append(img[0, 0].astype(float))
    gains = np.array(gains)
    base = _run(radiance)[0, 0].astype(float)
    assert gains[:, 1].std() > 2  # views differ
    ratio = gains[:, 1] / base[1]
    assert ratio.min() > 0.75 and ratio.max() < 1.25  # sRGB of [0.8, 1.2] x exposure
    assert not np.allclose(gains[:, 0] / gains[:, 1], gains[0, 0] / gains[0, 1])  # white balance moves


def test_captures_keep_their_keys_and_each_effect_changes_them(monkeypatch):
    from harness import machine

    base = CaptureOptions(angle_step=15.0, resolution=(320, 240), spp=2, noise=0.005)
    scene = CuboidOptions()
    # Pinned: the keys of this capture rendered by llvm with the pinned target. The effects left
    # the keys of commit 4843881 as they were; the render's code (variant and target) entered
    # the render key, renders became one call per power-of-two chunk of samples and the sensor model moved to float32 (issue 12), which changed every key once.
    monkeypatch.setattr(machine, "render_code", lambda variant: "llvm_ad_rgb:haswell/8")
    assert render_key(scene, base) == "bf3e8567c853"
    assert capture_key(scene, base, 0) == "a5661e7d5d94"
    keys = set()
    for name, value in (("cos4_falloff", True), ("vignetting", 0.3), ("chromatic_aberration", 0.001),
                        ("bayer", True), ("jpeg_quality", 50), ("jpeg_quality", 60), ("exposure_drift", 0.1),
                        ("white_balance_drift", 0.1)):
        changed = dataclasses.replace(base, **{name: value})
        assert render_key(scene, changed) == "bf3e8567c853"  # the sensor's, not the render's
        keys.add(capture_key(scene, changed, 0))
    assert len(keys) == 8 and "a5661e7d5d94" not in keys
    monkeypatch.setattr(machine, "render_code", lambda variant: "scalar_rgb")
    assert render_key(scene, base) != "bf3e8567c853", "a render of another variant is another render"


def test_the_effects_are_checked_in_a_sweep_file():
    import yaml

    from harness.errors import ConfigError
    from harness.sweep.parser import parse_sweep

    doc = "name: e\nscene: {type: cuboid}\ncapture: {%s}\n"
    sweep = parse_sweep(yaml.safe_load(doc % "jpeg_quality: [0, 50], bayer: true, vignetting: 0.2"))
    assert [c.config.capture.jpeg_quality for c in sweep.cells] == [0, 50]
    for bad, key in (("jpeg_quality: 101", "capture.jpeg_quality"), ("vignetting: 2", "capture.vignetting"),
                     ("bayer: 1", "capture.bayer"), ("chromatic_aberration: 0.5", "capture.chromatic_aberration")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            parse_sweep(yaml.safe_load(doc % bad))
