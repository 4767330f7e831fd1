"""Pure functions that had no direct test: pair lists, view angles, the sensor model, sRGB, the
stable hash, the chain's description and what the render cache key depends on. Hand-worked
numbers; nothing is rendered."""

import math
from dataclasses import replace

import numpy as np
import pytest

from harness.options import CaptureOptions, PreprocessStep, stable_hash
from harness.pipeline.preprocess import describe_steps
from harness.pipeline.reconstruct import all_pairs, ring_pairs
from harness.render.capture import SENSOR_ONLY, capture_key, render_key, view_angles
from harness.render.sensor import sensor, srgb_encode
from harness.subjects.cuboid import CuboidOptions


def test_ring_pairs_wrap_around_the_turntable():
    names = ["a", "b", "c", "d"]
    assert ring_pairs(names, 1) == [("a", "b"), ("a", "d"), ("b", "c"), ("c", "d")]
    assert ring_pairs(names, 2) == all_pairs(names)  # 2 successors each way covers a ring of 4
    assert len(ring_pairs([f"v{i}" for i in range(40)], 3)) == 120  # 40 views x 3, none twice
    assert ring_pairs(["a", "b"], 3) == [("a", "b")]


def test_all_pairs():
    assert all_pairs(["a", "b", "c"]) == [("a", "b"), ("a", "c"), ("b", "c")]
    assert all_pairs(["a"]) == []


def test_view_angles_cover_one_revolution():
    assert view_angles(CaptureOptions(angle_step=90.0)) == [0.0, 90.0, 180.0, 270.0]
    fifty = view_angles(CaptureOptions(angle_step=7.2))  # 360 / 7.2 = 50 despite binary floats
    assert len(fifty) == 50 and fifty[-1] == pytest.approx(352.8)
    assert len(view_angles(CaptureOptions(angle_step=7.0))) == 51  # floor(51.43)


def test_srgb_encode_hand_numbers():
    x = np.array([0.0, 0.0031308, 0.5, 1.0])
    # 12.92 x 0.0031308 = 0.040450; 1.055 x 0.5 ** (1 / 2.4) - 0.055 = 0.735357
    assert np.allclose(srgb_encode(x), [0.0, 0.040450, 0.735357, 1.0], atol=1e-6)


def test_sensor_without_noise_is_exposure_clip_srgb_and_8_bits():
    c = CaptureOptions(noise=0.0, full_well=0.0, exposure=1.0)
    radiance = np.array([[[0.0, 0.5, 2.0]]], np.float32)
    assert sensor(radiance, c, np.random.default_rng(0)).tolist() == [[[0, 188, 255]]]  # 0.735357 x 255
    doubled = sensor(radiance / 2, replace(c, exposure=2.0), np.random.default_rng(0))
    assert doubled.tolist() == [[[0, 188, 255]]]
    assert sensor(radiance, c, np.random.default_rng(0)).dtype == np.uint8


def test_sensor_noise_is_seeded_and_has_the_stated_spread():
    c = CaptureOptions(noise=0.02, full_well=0.0)
    flat = np.full((200, 200, 3), 0.25, np.float32)
    a = sensor(flat, c, np.random.default_rng(7))
    assert np.array_equal(a, sensor(flat, c, np.random.default_rng(7)))
    assert not np.array_equal(a, sensor(flat, c, np.random.default_rng(8)))
    # Back to linear: mean 0.25, sd = read noise (0.02) within sampling and quantisation error.
    lin = np.where(a / 255 <= 0.04045, a / 255 / 12.92, ((a / 255 + 0.055) / 1.055) ** 2.4)
    assert lin.mean() == pytest.approx(0.25, abs=0.002) and lin.std() == pytest.approx(0.02, rel=0.1)
    shot = sensor(flat, CaptureOptions(noise=0.0, full_well=100.0), np.random.default_rng(0))
    lin = ((shot / 255 + 0.055) / 1.055) ** 2.4
    assert lin.std() == pytest.approx(math.sqrt(0.25 / 100), rel=0.1)  # Poisson: sqrt(e) / full well


def test_stable_hash_depends_on_content_only():
    assert stable_hash({"a": 1, "b": [1, 2]}) == stable_hash({"b": (1, 2), "a": 1})
    assert stable_hash({"a": 1}) != stable_hash({"a": 1.5})
    assert len(stable_hash({"a": 1}, length=20)) == 20
    assert stable_hash(CaptureOptions()) == stable_hash(CaptureOptions())


def test_describe_steps():
    assert describe_steps(()) == "none"
    steps = (PreprocessStep("resize", (("factor", 0.9),)),
             PreprocessStep("clahe", (("clip_limit", 1.0), ("tile_grid", 8))))
    assert describe_steps(steps) == "resize(factor=0.9) > clahe(clip_limit=1.0, tile_grid=8)"


def test_render_key_ignores_sensor_only_options_and_capture_key_does_not():
    scene, base = CuboidOptions(), CaptureOptions()
    assert set(SENSOR_ONLY) == {"angle_step", "start_angle_deg", "sensor_seed", "noise", "full_well", "exposure", "k1", "k2", "p1", "p2", "cos4_falloff",
                                "vignetting", "chromatic_aberration", "bayer", "jpeg_quality", "exposure_drift",
                                "white_balance_drift"}  # the camera effects: tests/test_camera_effects.py
    for field, value in (("angle_step", 3.0), ("noise", 0.05), ("full_well", 1000.0), ("exposure", 2.0),
                         ("k1", 0.1), ("k2", 0.05), ("p1", 0.001), ("start_angle_deg", 4.5), ("sensor_seed", 0)):
        other = replace(base, **{field: value})
        assert render_key(scene, other) == render_key(scene, base), field
        if field not in ("angle_step", "start_angle_deg"):  # which renders, not how: the views' angles
            assert capture_key(scene, other, 0) != capture_key(scene, base, 0), field
    for field, value in (("fov_deg", 40.0), ("spp", 4), ("resolution", (640, 480)), ("distance_mm", 300.0),
                         ("focal_length_mm", 12.0), ("softboxes", 0.5), ("lamp", 0.5), ("shutter_s", 0.02),
                         ("placement_mm", (2.0, -1.0)), ("yaw_deg", 30.0)):
        assert render_key(scene, replace(base, **{field: value})) != render_key(scene, base), field
    assert capture_key(scene, base, 0) != capture_key(scene, base, 1)
    assert render_key(replace(scene, albedo=0.5), base) != render_key(scene, base)
    assert render_key(replace(scene, material="plastic"), base) != render_key(scene, base)
    assert render_key(replace(scene, material="plastic", roughness=0.4), base) != \
        render_key(replace(scene, material="plastic"), base)


def test_first_in_voxel_keeps_the_first_point_of_each_cube_as_a_row_unique_would():
    from harness.geometry import first_in_voxel

    # Cubes of 1: (0,0,0) holds points 0 and 2, (-1,0,0) point 1, (0,0,1) points 3 and 4.
    pts = np.array([[0.2, 0.1, 0.9], [-0.1, 0.5, 0.5], [0.9, 0.9, 0.0], [0.0, 0.0, 1.0], [0.5, 0.5, 1.5]])
    assert first_in_voxel(pts, 1.0).tolist() == [0, 1, 3]
    assert first_in_voxel(pts, 10.0).tolist() == [0, 1]  # (-1,0,0) is still its own cube at 10
    assert first_in_voxel(np.zeros((0, 3)), 1.0).tolist() == []
    rng = np.random.default_rng(3)
    many = rng.normal(0, 40, (20000, 3))
    _, ref = np.unique(np.floor(many / 0.25).astype(np.int64), axis=0, return_index=True)
    assert np.array_equal(first_in_voxel(many, 0.25), np.sort(ref))
    far = np.array([[0, 0, 0], [1e18, 0, 0], [0, 1e18, 1e18], [0.5, 0, 0]])  # ranges too wide to pack
    assert first_in_voxel(far, 1.0).tolist() == [0, 1, 2]
