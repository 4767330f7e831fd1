"""A subject written as a lab would write its own: a stepped block, outside the harness package.

Use it in a sweep file by its dotted path, with this folder on ``PYTHONPATH``::

    scene: {type: "stepped_block:SteppedBlock", height_mm: 30, step_mm: 15}

    PYTHONPATH=examples harness sweep examples/stepped-block.yaml

The block is ``width_mm`` (x) by ``depth_mm`` (y): its +x half is ``step_mm`` tall, its -x
half ``height_mm``, every face printed with a speckle. Its lengths are plane distances: the
top and the step above the turntable (``height``, ``step``) and the riser between them
(``riser``), each from planes fitted to the reconstructed points of those faces; the model is
scaled to ``height``.

What a subject needs, and nothing else: its options (a dataclass deriving from
SubjectOptions, each option declared with ``opt`` and a ``Spec``), its parts, its size on the
rig, its Mitsuba shapes (ids prefixed by their part), its ground-truth points and lengths, and
its measurement. Labels come from the rig's default label pass (the shape hit at each pixel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from harness.metrics import fit_plane, mean_abs, scaled_percent_errors
from harness.options import Spec, opt
from harness.subjects.base import PointTruth, Subject, SubjectOptions, TruthPoints
from harness.subjects.textures import albedo_map, pattern

LENGTHS = ("height", "step", "riser")
#: Length -> the two planes it is the distance between ("base" is the turntable's).
PLANES_OF = {"height": ("top", "base"), "step": ("step", "base"), "riser": ("top", "step")}
PLANE_PARTS = {"top": "top", "step": "step", "base": "turntable"}
MIN_PLANE_POINTS = 6


@dataclass(frozen=True, kw_only=True)
class SteppedBlockOptions(SubjectOptions):
    type: str = opt("stepped_block:SteppedBlock", Spec(str, sweep=False))
    #: Size of the block's footprint along x and y.
    width_mm: float = opt(40.0, Spec(float, lo=5.0, hi=500.0))
    depth_mm: float = opt(30.0, Spec(float, lo=5.0, hi=500.0))
    #: Height of the tall (-x) half, and of the step (+x half).
    height_mm: float = opt(30.0, Spec(float, lo=2.0, hi=500.0))
    step_mm: float = opt(15.0, Spec(float, lo=1.0, hi=500.0))
    #: Peak-to-peak albedo variation of the speckle on every face.
    texture_contrast: float = opt(0.8, Spec(float, lo=0.0, hi=1.0))


def plane_distance(a: tuple[np.ndarray, float], b: tuple[np.ndarray, float], pa: np.ndarray,
                   pb: np.ndarray) -> float:
    """Distance between two (nearly) parallel fitted planes: the mean of each point set's
    centroid's distance to the other plane."""
    (na, da), (nb, db) = a, b
    return 0.5 * (abs(nb @ pa.mean(0) - db) + abs(na @ pb.mean(0) - da))


class SteppedBlock(Subject):
    name = "stepped block"
    Options = SteppedBlockOptions
    VERSION = 1
    parts = ("top", "step", "side")
    references = ("height", "step")

    @classmethod
    def check(cls, options):
        if options.step_mm >= options.height_mm:
            return [("scene.step_mm", f"{options.step_mm:g} must be under height_mm ({options.height_mm:g})")]
        return []

    def _faces(self):
        """(part, centre, u, v, normal) of every visible face; u x v points along the normal."""
        o = self.options
        W, D, H, S = o.width_mm, o.depth_mm, o.height_mm, o.step_mm
        X, Y, Z = np.eye(3)
        return [
            ("top", np.array([-W / 4, 0, H]), X * W / 4, Y * D / 2, Z),
            ("step", np.array([W / 4, 0, S]), X * W / 4, Y * D / 2, Z),
            ("side", np.array([0, 0, (H + S) / 2]), Y * D / 2, Z * (H - S) / 2, X),  # the riser
            ("side", np.array([W / 2, 0, S / 2]), Y * D / 2, Z * S / 2, X),
            ("side", np.array([-W / 2, 0, H / 2]), -Y * D / 2, Z * H / 2, -X),
            ("side", np.array([0, D / 2, S / 2]), -X * W / 2, Z * S / 2, Y),
            ("side", np.array([-W / 4, D / 2, (H + S) / 2]), -X * W / 4, Z * (H - S) / 2, Y),
            ("side", np.array([0, -D / 2, S / 2]), X * W / 2, Z * S / 2, -Y),
            ("side", np.array([-W / 4, -D / 2, (H + S) / 2]), X * W / 4, Z * (H - S) / 2, -Y),
        ]

    def turntable_radius_mm(self):
        return 0.6 * math.hypot(self.options.width_mm, self.options.depth_mm) + 5.0

    def look_at_mm(self):
        return np.array([0.0, 0.0, self.options.height_mm / 2])

    def diagonal_mm(self):
        o = self.options
        return float(np.linalg.norm([o.width_mm, o.depth_mm, o.height_mm]))

    def footprint_radius_mm(self):
        return 0.5 * math.hypot(self.options.width_mm, self.options.depth_mm) * 1.05

    def shapes(self, ctx):
        out = {}
        for i, (part, c, u, v, n) in enumerate(self._faces()):
            shape = (max(8, int(2 * np.linalg.norm(v) * ctx.px_per_mm)), max(8, int(2 * np.linalg.norm(u) * ctx.px_per_mm)))
            p = pattern("speckle", shape, ctx.px_per_mm, self.options.texture_scale_mm, ctx.rng)
            m = np.eye(4)
            m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u, v, n, c
            out[f"{part}_{i}"] = {"type": "rectangle", "to_world": ctx.mi.ScalarTransform4f(m.tolist()),
                                  "bsdf": {"type": "diffuse", "reflectance": ctx.bitmap(
                                      albedo_map(p, 0.6, self.options.texture_contrast, (0.95, 0.95, 1.0)))}}
        return out

    def known_lengths(self):
        o = self.options
        return {"height": o.height_mm, "step": o.step_mm, "riser": o.height_mm - o.step_mm}

    def truth_points(self):
        g = (np.arange(16) + 0.5) / 16 * 1.9 - 0.95
        a, b = (x.reshape(-1, 1) for x in np.meshgrid(g, g))
        pts, parts, normals = [], [], []
        for part, c, u, v, n in self._faces():
            pts.append(c + a * u + b * v)
            parts += [part] * len(a)
            normals.append(np.tile(n, (len(a), 1)))
        return TruthPoints(np.concatenate(pts), tuple(parts), np.concatenate(normals))

    def measure(self, points: PointTruth, known, reference):
        planes, selected, notes = {}, {}, []
        row = {}
        for plane, part in PLANE_PARTS.items():
            sel = points.of(part)
            row[f"points_{plane}"] = len(sel)
            if len(sel) < MIN_PLANE_POINTS:
                notes.append(f"{plane}: {len(sel)} points")
                continue
            n, d, inliers = fit_plane(sel)
            planes[plane], selected[plane] = (n, d), sel[inliers]
        measured = {}
        for name, (p, q) in PLANES_OF.items():
            measured[name] = (plane_distance(planes[p], planes[q], selected[p], selected[q])
                              if p in planes and q in planes else math.nan)
        errors = scaled_percent_errors(measured, known, reference)
        scale = known[reference] / measured[reference] if math.isfinite(measured[reference]) else math.nan
        for name in LENGTHS:
            row[f"length_{name}_mm"] = scale * measured[name]
        for name, e in errors.items():
            row[f"pct_error_{name}"] = e
        row["mean_abs_pct_error"] = mean_abs(errors.values())
        row["reference_length"] = reference
        row["measure_notes"] = f"too few points on {', '.join(notes)}" if notes else ""
        return row
