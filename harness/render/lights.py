"""The rig's direct-light integrator: every light of a view in one render, each with its own
number of samples.

Mitsuba's ``direct`` integrator picks one light per light sample at random, so a rig with a
lamp and two soft boxes rendered in one pass carries the grain of that choice (0.70 % of full
scale on the backdrop against 0.30 % for one box alone, issue 13); so each light used to be
rendered apart and the renders summed, each pass tracing the camera rays, intersecting the
subject and reading its textures again (a paper-rig view took three such passes, the
dragonfly's six). This integrator traces each camera ray once and, at the surface it hits, takes
every light in turn: a point light (a delta position: its one sample is exact) once, an area
light ``area_samples`` times, its samples stratified over the emitter (sample ``j`` of ``n``
draws the emitter's first coordinate from ``[j / n, (j + 1) / n)``), each a shadow ray and a
BSDF evaluation with the estimate divided by ``n``; plus the radiance of an emitter the camera
sees. No BSDF samples: the lamp is a point, and a soft box is large against the plastic's lobe.
Light is additive and each estimate is unbiased, so the render's expectation is the sum of the
per-light renders'; with the lamp alone it is Mitsuba's ``direct`` with ``bsdf_samples`` 0
(tested to float rounding).

Registered as ``harness_direct`` once per process and variant (:func:`register`); the class is
made for the variant set, as Mitsuba's Python plugins must be.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: The integrator's plugin name in a scene dict.
PLUGIN = "harness_direct"

_registered: set[str] = set()


def register(mi: Any) -> None:
    """Register :data:`PLUGIN` with Mitsuba for its current variant (idempotent)."""
    variant = mi.variant()
    if variant in _registered:
        return
    import drjit as dr

    class HarnessDirect(mi.SamplingIntegrator):
        def __init__(self, props):
            super().__init__(props)
            self.area_samples = int(props.get("area_samples", 4))
            if self.area_samples < 1:
                raise ValueError(f"area_samples must be at least 1, not {self.area_samples}")

        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(ray, active)
            valid = active & si.is_valid()
            result = dr.select(valid, si.emitter(scene, valid).eval(si, valid), mi.Color3f(0.0))
            bsdf = si.bsdf(ray)
            ctx = mi.BSDFContext()
            for emitter in scene.emitters():
                delta = mi.has_flag(emitter.flags(), mi.EmitterFlags.DeltaPosition)
                n = 1 if delta else self.area_samples
                for j in range(n):
                    u = sampler.next_2d(valid)
                    if n > 1:
                        u = mi.Point2f((u.x + j) / n, u.y)
                    ds, weight = emitter.sample_direction(si, u, valid)
                    seen = valid & (ds.pdf > 0)
                    seen &= ~scene.ray_test(si.spawn_ray_to(ds.p), seen)
                    f = bsdf.eval(ctx, si, si.to_local(ds.d), seen)
                    result += dr.select(seen, f * weight * (1.0 / n), mi.Color3f(0.0))
            return result, valid, []

        def aov_names(self):
            return []

        def to_string(self):
            return f"HarnessDirect[area_samples={self.area_samples}]"

    mi.register_integrator(PLUGIN, lambda props: HarnessDirect(props))
    _registered.add(variant)


def integrator(area_samples: int) -> dict:
    """The scene dict entry of the integrator with ``area_samples`` samples per area light."""
    return {"type": PLUGIN, "area_samples": int(area_samples)}


def rect_matrix(centre, u, v, normal) -> np.ndarray:
    """Matrix of a Mitsuba rectangle: half-extent vectors ``u``, ``v``, normal, centre."""
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u, v, normal, centre
    return m


#: Where the two soft boxes stand in the rig frame: azimuth either side of the camera, elevation
#: above the subject's mid-height (degrees), their horizontal distance as a fraction of the way
#: to the side walls, and their side as a fraction of their distance.
SOFTBOX_AZIMUTH_DEG, SOFTBOX_ELEVATION_DEG, SOFTBOX_WALL_FRACTION, SOFTBOX_SIZE = 50.0, 35.0, 0.8, 0.6
#: The lamp's irradiance on a face it lights head-on (its intensity / distance^2).
LAMP_IRRADIANCE = 2.5


def softboxes(target: np.ndarray, wall_mm: float, level: float, balance: float = 0.0) -> dict[str, dict]:
    """The rig's two soft boxes (rig frame, angle 0): square area emitters left and right of the
    camera, inside the backdrop's side walls, facing the subject; ``level`` 1 gives each about
    the irradiance the lamp gives a face it lights head-on (radiance x solid angle); ``balance``
    brightens the left one by that fraction and dims the right one as much."""
    a, e = math.radians(SOFTBOX_AZIMUTH_DEG), math.radians(SOFTBOX_ELEVATION_DEG)
    r_h = SOFTBOX_WALL_FRACTION * wall_mm / math.sin(a)
    r = r_h / math.cos(e)
    side = SOFTBOX_SIZE * r
    radiance = level * LAMP_IRRADIANCE * r * r / (side * side)
    out = {}
    for name, sign in (("softbox_left", -1.0), ("softbox_right", 1.0)):
        centre = target + np.array([sign * r_h * math.sin(a), -r_h * math.cos(a), r * math.sin(e)])
        normal = (target - centre) / np.linalg.norm(target - centre)
        u = np.cross([0.0, 0.0, 1.0], normal)
        u /= np.linalg.norm(u)
        v = np.cross(normal, u)
        out[name] = {"matrix": rect_matrix(centre, u * side / 2, v * side / 2, normal),
                     "radiance": radiance * (1.0 - sign * balance)}
    return out
