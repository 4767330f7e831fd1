"""A trial's draws in the renders (issue 32): a seed that moves the specimen moves its renders and
the ground truth with them, and nothing else; a start angle turns the views; a held sensor makes
two seeds' images the same."""

import dataclasses

import cv2
import numpy as np
import pytest

from harness.geometry import project
from harness.options import CaptureOptions
from harness.render.capture import make_capture, render_key, view_angles
from harness.render.folder import load_truth
from harness.render.lights import softboxes
from harness.render.rig import Renderer, camera_pose, intrinsics, placement
from harness.store.layout import Layout
from harness.subjects import subject_for
from harness.subjects.cuboid import CuboidOptions

SCENE = CuboidOptions(size_mm=(60.0, 40.0, 30.0))
TINY = CaptureOptions(resolution=(160, 120), spp=2, noise=0.0, full_well=0.0)
PLACED = dataclasses.replace(TINY, placement_mm=(6.0, -4.0), yaw_deg=35.0)


def test_the_start_angle_turns_every_view_and_the_soft_boxes_balance():
    c = dataclasses.replace(TINY, angle_step=90.0, start_angle_deg=4.5)
    assert view_angles(c) == [4.5, 94.5, 184.5, 274.5]
    boxes = softboxes(np.array([0.0, 0.0, 15.0]), 120.0, 1.0, balance=0.2)
    assert boxes["softbox_left"]["radiance"] / boxes["softbox_right"]["radiance"] == pytest.approx(1.2 / 0.8)
    assert placement(TINY) is None  # centred: no transform at all, the renders keep their bits
    p = placement(PLACED)
    # the subject's origin stands at (6, -4) on the disc: the disc's centre, in the object frame,
    # is that point seen from the turned subject
    assert p[:3, :3] @ np.array([6.0, -4.0, 0.0]) + p[:3, 3] == pytest.approx(np.zeros(3), abs=1e-12)


@pytest.mark.slow
def test_a_placed_subject_is_rendered_where_its_ground_truth_says():
    subject = subject_for(SCENE)
    ids = subject.part_ids()
    renderer = Renderer(subject, PLACED)
    centred = Renderer(subject, TINY)
    try:
        rgb, pos, labels = renderer.render(20.0)
        rgb0, pos0, labels0 = centred.render(20.0)
    finally:
        renderer.close()
        centred.close()
    assert not np.array_equal(rgb, rgb0)
    assert render_key(SCENE, PLACED) != render_key(SCENE, TINY)
    # Every pixel that sees the cuboid: its true position projects onto that pixel's centre
    # through the ground-truth pose of the placed subject.
    R, t = camera_pose(subject, PLACED, 20.0)
    cam = intrinsics(PLACED)
    faces = np.isin(labels, [ids[f] for f in ("+x", "-x", "+y", "-y", "top")])
    assert faces.sum() > 500
    v, u = np.nonzero(faces)
    uv, _ = project(cam, R, t, pos[faces].astype(float))
    assert np.abs(uv - (np.stack([u, v], axis=1) + 0.5)).max() < 0.01  # pixel centres
    # The disc turns about the turntable axis, not the subject's: its points lie within its
    # radius of where the axis is in the object frame, and some lie beyond it from the origin.
    disc = pos[labels == ids["turntable"]].astype(float)
    axis = placement(PLACED)[:3, 3]  # the turntable axis (its origin) in the object frame
    assert np.linalg.norm(axis[:2]) == pytest.approx(np.hypot(6.0, -4.0))
    radius = renderer._radius
    assert np.mean(np.abs(disc[:, 2]) < 1e-3) > 0.9  # its top (the rest: its rim's side)
    assert np.hypot(*(disc[:, :2] - axis[:2]).T).max() <= radius + 1e-3
    assert np.hypot(*disc[:, :2].T).max() > radius + 1.0


@pytest.mark.slow
def test_a_held_sensor_gives_every_seed_the_same_images(tmp_path):
    layout = Layout(tmp_path / "results", tmp_path / "cache")
    held = dataclasses.replace(TINY, angle_step=120.0, noise=0.01, full_well=5000.0, sensor_seed=0)
    free = dataclasses.replace(held, sensor_seed=-1)
    images = {}
    for name, capture in (("held", held), ("free", free)):
        for seed in (0, 1):
            folder = make_capture(layout, SCENE, capture, seed).path
            images[name, seed] = [cv2.imread(str(folder / "images" / f"view_{i:03d}.png")) for i in range(3)]
    assert all(np.array_equal(a, b) for a, b in zip(images["held", 0], images["held", 1]))
    assert not any(np.array_equal(a, b) for a, b in zip(images["free", 0], images["free", 1]))
    # seed 0's noise either way: the held sensor is seed 0's
    assert all(np.array_equal(a, b) for a, b in zip(images["held", 0], images["free", 0]))
    truth = load_truth(make_capture(layout, SCENE, dataclasses.replace(held, start_angle_deg=10.0), 0).path)
    assert [v["angle_deg"] for v in truth["views"]] == [10.0, 130.0, 250.0]


@pytest.mark.slow
def test_a_sweep_with_trials_renders_each_trial_once_and_tables_its_draws(tmp_path):
    """Two seeds x two preprocessing settings with every factor drawn: two render sets (one per
    trial, shared by both settings), the draws in the table, and both trials reconstruct."""
    import harness

    sweep = {"name": "trials", "scene": {"type": "cuboid", "size_mm": [60, 40, 30]},
             "capture": {"angle_step": 15, "resolution": [320, 240], "spp": 2, "noise": 0.005},
             "preprocess": [{"op": "clahe", "clip_limit": [1.0, 2.0]}], "seeds": [0, 1],
             "trials": {"vary": ["placement", "start_angle", "lights", "texture", "sensor"], "placement_mm": 2.0}}
    outcome = harness.run_sweep(sweep, out=tmp_path / "out", cache=tmp_path / "cache")
    t = outcome.table
    assert t["status"].tolist() == ["ok"] * 4
    assert (tmp_path / "cache" / "renders").is_dir() and len(list((tmp_path / "cache" / "renders").iterdir())) == 2
    per_seed = t.groupby("seed")[["trial_placement_x_mm", "trial_start_angle_deg", "trial_lamp",
                                  "trial_texture_seed"]].nunique()
    assert (per_seed == 1).all().all()  # each trial's settings share its draws
    assert t.groupby("seed")["trial_placement_x_mm"].first().nunique() == 2
    assert set(t["trial_vary"]) == {"placement start_angle lights texture sensor"}
    assert (t["trial_softbox_balance"] == 0).all() and t["trial_lamp"].between(0.9, 1.1).all()  # the lamp alone
    assert (t["mean_abs_pct_error"] < 2.0).all()


@pytest.mark.slow
def test_a_coarser_capture_shares_the_finer_ones_views_bit_for_bit(tmp_path, tiny_scene):
    """A 60-degree capture made after a 30-degree one links its views (the same photographs:
    noise seeded by the angle) instead of applying the sensor model again; the bytes equal a
    60-degree capture made alone, and a damaged shared view is discarded and made again."""
    import os
    import shutil

    fine = CaptureOptions(angle_step=30.0, resolution=(96, 72), spp=2, noise=0.01, exposure_drift=0.02)
    coarse = dataclasses.replace(fine, angle_step=60.0)
    shared = Layout(tmp_path / "r", tmp_path / "shared")
    a = make_capture(shared, tiny_scene, fine, seed=3).path
    b = make_capture(shared, tiny_scene, coarse, seed=3).path
    alone = make_capture(Layout(tmp_path / "r2", tmp_path / "alone"), tiny_scene, coarse, seed=3).path
    names = sorted(p.name for p in (alone / "images").iterdir())
    assert len(names) == 6
    for sub in ("images", "labels"):
        for k, name in enumerate(names):  # view k at 60 k degrees is the finer capture's view 2k
            assert (b / sub / name).read_bytes() == (alone / sub / name).read_bytes()
            assert os.stat(b / sub / name).st_ino == os.stat(a / sub / sorted(os.listdir(a / sub))[2 * k]).st_ino
    other_seed = make_capture(shared, tiny_scene, coarse, seed=4).path  # another noise: nothing shared
    assert (other_seed / "images" / names[1]).read_bytes() != (b / "images" / names[1]).read_bytes()

    views = sorted((tmp_path / "shared" / "views").iterdir())
    assert len(views) == 12 + 6  # seed 3's twelve views, seed 4's six
    damaged = next(v for v in views if os.path.samefile(v / "image.png", b / "images" / names[1]))
    (damaged / "image.png").unlink()
    (damaged / "image.png").write_bytes(b"not a png")  # replaced, so the captures' links keep their bytes
    shutil.rmtree(b)
    again = make_capture(shared, tiny_scene, coarse, seed=3).path
    assert (again / "images" / names[1]).read_bytes() == (alone / "images" / names[1]).read_bytes()
    assert (damaged / "entry.json").exists() and (damaged / "image.png").read_bytes() != b"not a png"  # made again
    (damaged / "labels.png").unlink()
    os.mkfifo(damaged / "labels.png")  # a FIFO in a shared cache is refused unread, never waited on
    shutil.rmtree(again)
    healed = make_capture(shared, tiny_scene, coarse, seed=3).path
    assert (healed / "labels" / names[1]).read_bytes() == (alone / "labels" / names[1]).read_bytes()
