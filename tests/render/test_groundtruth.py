"""Ground-truth positions as quantised depth (harness.render.groundtruth): hand-worked pixels, a plane
seen obliquely, no-hit pixels, far scenes, refused input; and a capture's positions are its
render's file, stored once."""

import numpy as np
import pytest

from harness.geometry import look_at
from harness.render import groundtruth as gt


def positions_of_plane(R, t, f, cx, cy, w, h, normal, d):
    """Exact points where each pixel-centre ray meets the plane n . X = d (object frame)."""
    x, y = gt.pixel_rays(w, h, f, cx, cy)
    rays = np.stack([x, y, np.ones_like(x)], axis=-1) @ R  # object-frame directions (R^T r)
    C = -R.T @ t
    s = (d - normal @ C) / (rays @ normal)
    return (C + s[..., None] * rays).astype(np.float32)


def test_a_hand_worked_pixel():
    # Camera at the origin looking down +z (R = I, t = 0), f = 100, centre (2, 1.5), 4 x 3 px.
    # Pixel (col 3, row 0) has centre (3.5, 0.5): ray (0.015, -0.01, 1). At depth 200 mm the
    # point is (3, -2, 200).
    pos = np.zeros((3, 4, 3), np.float32)
    pos[0, 3] = (3.0, -2.0, 200.0)
    enc = gt.encode(pos, np.eye(3), np.zeros(3), 100.0, 2.0, 1.5)
    assert enc["depth_quantum_mm"] == 2.0 ** -14
    code = np.ascontiguousarray(enc["depth_planes"].transpose(1, 2, 0)).view(np.int32)[..., 0]
    assert code[0, 3] == 200 * 2 ** 14 and np.count_nonzero(code) == 1
    back = gt.decode(enc)
    assert np.array_equal(back[0, 3], np.float32([3.0, -2.0, 200.0]))
    assert not back[np.arange(3)[:, None] * 0 + 1].any()  # row 1: nothing hit, all zero


def test_an_oblique_plane_round_trips_within_a_quantum():
    w, h, f = 64, 48, 80.0
    R, t = look_at(np.array([40.0, -250.0, 120.0]), np.array([0.0, 0.0, 10.0]))
    # A plane through the target, turned 40 degrees away from facing the camera: every ray
    # meets it in front.
    n = np.array([0.64, -0.77, 0.0])
    pos = positions_of_plane(R, t, f, w / 2, h / 2, w, h, n, float(n @ [0.0, 0.0, 10.0]))
    assert (np.einsum("hwj,j->hw", pos.astype(float), R[2]) + t[2]).min() > 0
    back = gt.decode(gt.encode(pos, R, t, f, w / 2, h / 2))
    # Half a quantum of depth, plus float32 rounding of coordinates of a few hundred mm.
    assert np.abs(back - pos).max() < 1e-4
    assert back.dtype == np.float32 and back.shape == pos.shape


def test_far_scenes_get_a_coarser_quantum_and_hits_never_read_as_empty():
    pos = np.zeros((2, 2, 3), np.float32)
    pos[0, 0] = (0, 0, 1e5)  # 100 m: over 2^30 quanta of 2^-14 mm
    pos[1, 1] = (0, 0, 1e-6)  # nearer than half a quantum
    enc = gt.encode(pos, np.eye(3), np.zeros(3), 10.0, 1.0, 1.0)
    assert enc["depth_quantum_mm"] > 2.0 ** -14
    back = gt.decode(enc)
    assert abs(back[0, 0, 2] - 1e5) <= enc["depth_quantum_mm"]
    assert np.any(back[1, 1] != 0), "a hit stays a hit"
    assert not back[0, 1].any() and not back[1, 0].any()


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="H, W, 3"):
        gt.encode(np.zeros((4, 4)), np.eye(3), np.zeros(3), 1.0, 0.0, 0.0)
    behind = np.zeros((1, 1, 3), np.float32)
    behind[0, 0] = (0, 0, -5)
    with pytest.raises(ValueError, match="behind the camera"):
        gt.encode(behind, np.eye(3), np.zeros(3), 1.0, 0.5, 0.5)
    enc = gt.encode(np.zeros((2, 2, 3), np.float32), np.eye(3), np.zeros(3), 1.0, 1.0, 1.0)
    for broken in ({k: v for k, v in enc.items() if k != "pinhole"},
                   dict(enc, depth_planes=enc["depth_planes"][:3]),
                   dict(enc, depth_quantum_mm=np.float64(0))):
        with pytest.raises(ValueError, match="not a depth encoding"):
            gt.decode(broken)


@pytest.mark.slow
def test_a_captures_positions_are_its_renders_file_and_match_the_renderer(tiny_render, tiny_scene, tiny_capture,
                                                                         cache_layout):
    from harness.geometry import Camera
    from harness.render.capture import render_key
    from harness.render.folder import load_positions, load_truth, positions_file
    from harness.render.rig import Renderer, View
    from harness.store.layout import render_file
    from harness.subjects import subject_for

    truth = load_truth(tiny_render.path)
    cam = Camera(**truth["camera"])
    view = truth["views"][2]
    stored = positions_file(tiny_render.path, view["name"])
    render = render_file(cache_layout.render_dir(render_key(tiny_scene, tiny_capture)), view["angle_deg"], ".npz")
    assert stored.stat().st_ino == render.stat().st_ino, "linked, not stored twice"
    renderer = Renderer(subject_for(tiny_scene), tiny_capture)
    try:
        exact = renderer.subject.render(View(renderer, view["angle_deg"]))[1]
    finally:
        renderer.close()
    decoded = load_positions(tiny_render.path, view["name"], cam)
    hit = np.any(exact != 0, axis=-1)
    assert np.array_equal(hit, np.any(decoded != 0, axis=-1))
    assert np.abs(decoded - exact)[hit].max() < 1e-3  # the renderer's own ray rounding, in mm
