"""The rig's direct-light integrator (harness.render.lights, issue 31): every light in one render,
each with its own samples. Known answers: with one light and one sample it is Mitsuba's own
``direct`` integrator to the bit; with every light its expectation is the sum of the per-light
renders; stratified samples cut the grain."""

import dataclasses

import numpy as np
import pytest

from harness.options import CaptureOptions
from harness.render.lights import integrator, register
from harness.render.rig import Renderer
from harness.subjects import subject_for
from harness.subjects.cuboid import CuboidOptions

TINY = CaptureOptions(resolution=(96, 72), spp=4, noise=0.0, full_well=0.0)
GLOSSY = CuboidOptions(material="plastic", roughness=0.3)


@pytest.fixture
def rig():
    renderer = Renderer(subject_for(GLOSSY), dataclasses.replace(TINY, softboxes=1.0))
    register(renderer.mi)
    yield renderer
    renderer.close()


def _render(rig, d: dict, spp: int, seed: int = 3) -> np.ndarray:
    mi = rig.mi
    scene = mi.load_dict(d)
    return np.array(mi.render(scene, sensor=scene.sensors()[0], spp=spp, seed=seed), dtype=np.float64)[..., :3]


def _scene(rig, lights, integ: dict) -> dict:
    d = rig.scene_dict(20.0, (), lights)
    d["sensor"]["sampler"] = dict(d["sensor"]["sampler"], type="multijitter")
    return d | {"integrator": integ}


@pytest.mark.parametrize("light", ["lamp", "softbox_left"])
def test_one_light_at_one_sample_is_mitsubas_direct_integrator_to_the_bit(rig, light):
    mitsuba = _render(rig, _scene(rig, (light,), {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}), 8)
    ours = _render(rig, _scene(rig, (light,), integrator(1)), 8)
    assert mitsuba.max() > 0.05  # the light reaches the subject
    assert np.array_equal(ours, mitsuba)


def test_every_light_in_one_render_is_the_sum_of_the_per_light_renders(rig):
    """Light is additive and each estimate unbiased: at many samples the one render and the sum
    of Mitsuba's renders of each light agree to their remaining grain."""
    lights = ("lamp", "softbox_left", "softbox_right")
    assert rig.lights() == lights
    spp = 256
    # Mitsuba's direct counts a point light once per emitter sample (its delta branch is not
    # divided by emitter_samples: 4 samples read 4 times the lamp), so the lamp's reference
    # takes one.
    apart = sum(_render(rig, _scene(rig, (name,), {"type": "direct", "emitter_samples": 1 if name == "lamp" else 4,
                                                   "bsdf_samples": 0}), spp, 5)
                for name in lights)
    together = _render(rig, _scene(rig, lights, integrator(4)), spp, 6)
    assert together.mean() == pytest.approx(apart.mean(), rel=2e-3)
    # Pixel by pixel over the image (edges included): the difference is grain, not a bias.
    assert np.sqrt(np.mean((together - apart) ** 2)) < 0.01 * apart.max()
    box_only = _render(rig, _scene(rig, ("softbox_left", "softbox_right"), integrator(4)), spp, 6)
    lamp_only = _render(rig, _scene(rig, ("lamp",), integrator(4)), spp, 6)
    assert np.abs(box_only + lamp_only - together).max() < 0.05 * together.max()


def test_more_soft_box_samples_less_grain(rig):
    """Grain on the backdrop above the subject against a 512-spp reference: stratified samples
    of a box (sample j of n in the j-th strip) fall faster than 1/sqrt(n) would give."""
    lights = ("softbox_left", "softbox_right")
    ref = _render(rig, _scene(rig, lights, integrator(8)), 512, 9)
    band = slice(0, 12)

    def grain(n):
        img = _render(rig, _scene(rig, lights, integrator(n)), 16, 1)
        return float(np.sqrt(np.mean((img[band] - ref[band]) ** 2)))

    g1, g4 = grain(1), grain(4)
    assert g4 < 0.5 * g1  # independent samples would give 0.5


def test_area_samples_must_be_positive(rig):  # (the rig fixture makes these slow)
    with pytest.raises(Exception, match="at least 1"):
        rig.mi.load_dict({"type": "harness_direct", "area_samples": 0})


@pytest.mark.slow
def test_a_lamp_only_rig_keeps_mitsubas_direct_and_its_render_key():
    """The clean rig renders as it always did: its scene names Mitsuba's integrator and its key
    does not name the area lights' version (its renders and the golden table stay valid)."""
    from harness.render.capture import render_key

    renderer = Renderer(subject_for(GLOSSY), TINY)
    try:
        assert renderer.scene_dict(0.0)["integrator"] == {"type": "direct"}
        lit = Renderer(subject_for(GLOSSY), dataclasses.replace(TINY, softboxes=1.0, light_samples=3))
        assert lit.scene_dict(0.0)["integrator"] == integrator(3)
        lit.close()
    finally:
        renderer.close()
    keys = {render_key(GLOSSY, c) for c in (TINY, dataclasses.replace(TINY, softboxes=1.0),
                                           dataclasses.replace(TINY, softboxes=1.0, light_samples=3))}
    assert len(keys) == 3


@pytest.mark.slow
@pytest.mark.parametrize("blur", [False, True])
def test_a_posed_scene_renders_each_angle_as_a_fresh_renderer_would(blur):
    """A rig with area lights loads each scene once and re-poses it for every angle: a view's
    render, positions and labels do not depend on which angles the renderer rendered before
    (processes that split a capture's views agree), with motion blur's sub-frames too (the scene
    is posed back at the nominal angle, where the ground truth is); and the positions equal a
    freshly loaded scene's, to the bit."""
    lit = dataclasses.replace(TINY, softboxes=1.0, lamp=0.35, light_samples=2,
                              **({"shutter_s": 0.5, "turntable_dps": 12.0} if blur else {}))
    first = Renderer(subject_for(GLOSSY), lit)
    other = Renderer(subject_for(GLOSSY), lit)
    try:
        assert first.posable and (len(first.exposure_frames(30.0)) > 1) == blur
        a = first.render(30.0)
        other.render(75.0)
        other.render(10.0)
        b = other.render(30.0)
        for x, y in zip(a, b):
            assert np.array_equal(x, y)
        assert len(first._scenes) == 1  # the cuboid: one scene, loaded once
        mi = first.mi
        fresh = mi.load_dict(first.scene_dict(30.0))
        assert np.array_equal(a[1], first.positions(fresh))
    finally:
        first.close()
        other.close()
