"""The calibration cuboid (paper Fig. 2): a box of known size with a pattern on its faces, and
its six lengths measured from planes fitted to the reconstructed points of each face.

Lengths (two edges per dimension, at different places), in the object frame where the cuboid
spans x in [-X/2, X/2], y in [-Y/2, Y/2], z in [0, Z]:

* ``x1``: top edge of the +y face;        ``x2``: bottom edge of the -y face;
* ``y1``: top edge of the +x face;        ``y2``: bottom edge of the -x face;
* ``z1``: vertical edge where +x meets +y; ``z2``: vertical edge where -x meets -y.

Each corner is the intersection of three planes fitted robustly to the reconstructed points of
the faces that meet there; the bottom face is the turntable's plane. The model is scaled so the
reference length (default y1) has its known value, and each other length gets the paper's
Eq. 6, ``%E = (known - measured) / known x 100``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from harness.metrics import fit_plane, flatness, intersect_planes, mean_abs, scaled_percent_errors
from harness.options import TEXTURES, Spec, opt
from harness.subjects.base import Face, PointTruth, Subject, SubjectOptions, TruthPoints
from harness.subjects.textures import albedo_map, pattern, printed_normals

LENGTH_NAMES = ("x1", "x2", "y1", "y2", "z1", "z2")
FACE_NAMES = ("+x", "-x", "+y", "-y", "top")
#: For each length, the two corners it joins; each corner is the three planes meeting there.
LENGTH_CORNERS = {
    "x1": (("+x", "+y", "top"), ("-x", "+y", "top")),
    "x2": (("+x", "-y", "bottom"), ("-x", "-y", "bottom")),
    "y1": (("+x", "+y", "top"), ("+x", "-y", "top")),
    "y2": (("-x", "+y", "bottom"), ("-x", "-y", "bottom")),
    "z1": (("+x", "+y", "top"), ("+x", "+y", "bottom")),
    "z2": (("-x", "-y", "top"), ("-x", "-y", "bottom")),
}
#: Plane -> the part whose points it is fitted to.
PLANE_PARTS = {"+x": "+x", "-x": "-x", "+y": "+y", "-y": "-y", "top": "top", "bottom": "turntable"}
MIN_PLANE_POINTS = 6
GT_POINTS_PER_FACE = 24  # the ground-truth model's grid over each face is this many squared


@dataclass(frozen=True, kw_only=True)
class CuboidOptions(SubjectOptions):
    """The calibration cuboid. Lengths are in millimetres, in the object frame."""

    type: str = opt("cuboid", Spec(str, sweep=False))
    #: Cuboid edge lengths along the object's x, y and z axes (z is up, the turntable axis).
    size_mm: tuple[float, float, float] = opt((60.0, 40.0, 30.0), Spec(float, n=3, lo=1.0, hi=1000.0))
    #: Surface of the cuboid's faces: a pattern printed on them (random speckles, band-limited
    #: noise), ``plain``, or ``printed``: the part itself 3D-printed in one colour, with layer lines
    #: ``layer_mm`` high in relief (a normal map) and faint print defects.
    texture: str = opt("speckle", Spec(str, choices=TEXTURES))
    #: Peak-to-peak albedo variation of the pattern, 0 (invisible) to 1 (black on white).
    texture_contrast: float = opt(0.8, Spec(float, lo=0.0, hi=1.0))
    #: Mean albedo of the faces.
    albedo: float = opt(0.6, Spec(float, lo=0.02, hi=0.98))
    #: Layer height of a ``printed`` cuboid, mm: its layer lines' pitch (its top's infill lines
    #: are two layers apart).
    layer_mm: float = opt(0.2, Spec(float, lo=0.05, hi=1.0), omit_default=True)


def cuboid_lengths(planes: dict[str, tuple[np.ndarray, float]]) -> tuple[dict[str, float], dict[str, str]]:
    """The six lengths from fitted planes; lengths needing a missing plane are NaN with a reason."""
    lengths, reasons = {}, {}
    for name, (c1, c2) in LENGTH_CORNERS.items():
        missing = sorted({p for p in c1 + c2 if p not in planes})
        if missing:
            lengths[name] = math.nan
            reasons[name] = "no plane for " + ", ".join(missing)
            continue
        try:
            a = intersect_planes([planes[p] for p in c1])
            b = intersect_planes([planes[p] for p in c2])
        except ValueError as exc:
            lengths[name], reasons[name] = math.nan, str(exc)
            continue
        lengths[name] = float(np.linalg.norm(a - b))
    return lengths, reasons


class Cuboid(Subject):
    """The paper's calibration cuboid."""

    name = "cuboid"
    Options = CuboidOptions
    VERSION = 1
    parts = FACE_NAMES
    references = ("y1", "x1", "x2", "y2", "z1", "z2")

    # -- geometry ----------------------------------------------------------------------------

    def faces(self) -> list[Face]:
        """The five visible faces of the cuboid (the bottom lies on the turntable)."""
        sx, sy, sz = self.options.size_mm
        X, Y, Z = np.eye(3)
        return [
            Face("+x", np.array([sx / 2, 0, sz / 2]), Y * sy / 2, Z * sz / 2, X),
            Face("-x", np.array([-sx / 2, 0, sz / 2]), -Y * sy / 2, Z * sz / 2, -X),
            Face("+y", np.array([0, sy / 2, sz / 2]), -X * sx / 2, Z * sz / 2, Y),
            Face("-y", np.array([0, -sy / 2, sz / 2]), X * sx / 2, Z * sz / 2, -Y),
            Face("top", np.array([0, 0, sz]), X * sx / 2, Y * sy / 2, Z),
        ]

    def flat_faces(self) -> dict[str, Face]:
        return {f.name: f for f in self.faces()}

    def texture_px_per_mm(self) -> float:
        return 4.0 / self.options.layer_mm if self.options.texture == "printed" else 0.0

    def turntable_radius_mm(self) -> float:
        sx, sy, _ = self.options.size_mm
        return 0.6 * math.hypot(sx, sy) + 5.0

    def look_at_mm(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.options.size_mm[2] / 2.0])

    def diagonal_mm(self) -> float:
        return float(np.linalg.norm(self.options.size_mm))

    def footprint_radius_mm(self) -> float:
        sx, sy, _ = self.options.size_mm
        return 0.5 * math.hypot(sx, sy) * 1.05

    # -- rendering ---------------------------------------------------------------------------

    def shapes(self, ctx) -> dict[str, dict]:
        o = self.options
        out = {}
        for face in self.faces():
            w_mm, h_mm = 2 * np.linalg.norm(face.u), 2 * np.linalg.norm(face.v)
            shape = (min(2048, int(h_mm * ctx.px_per_mm)), min(2048, int(w_mm * ctx.px_per_mm)))
            scale = o.layer_mm if o.texture == "printed" else o.texture_scale_mm  # printed: its defects' size
            p = pattern(o.texture, shape, ctx.px_per_mm, scale, ctx.rng)
            albedo = albedo_map(p, o.albedo, o.texture_contrast, (1.0, 0.95, 0.85))
            bsdf = {"type": "diffuse", "reflectance": ctx.bitmap(albedo)}
            if o.texture == "printed":  # printed upright: layer lines on the walls, infill lines on top
                normals = printed_normals(shape, ctx.px_per_mm, o.layer_mm, ctx.rng, raster=face.name == "top")
                bsdf = {"type": "normalmap", "normalmap": dict(ctx.bitmap(normals), raw=True), "bsdf": bsdf}
            out[f"{face.name}_face"] = {"type": "rectangle", "to_world": ctx.mi.ScalarTransform4f(face.matrix()),
                                        "bsdf": bsdf}
        return out

    def render(self, view):
        """One radiance pass; labels from the exact positions (the faces are planes)."""
        scene = view.load()
        rgb = view.radiance(scene)
        position = view.positions(scene)
        return rgb, position, self.label_parts(position)

    def label_parts(self, position: np.ndarray) -> np.ndarray:
        """Part label of every pixel from its object-frame position."""
        ids = self.part_ids()
        sx, sy, sz = self.options.size_mm
        tol = 1e-3 * max(sx, sy, sz)
        if self.options.targets is not None:  # printed targets sit LIFT_MM above their surface
            from harness.targets.spec import LIFT_MM

            tol = max(tol, 2 * LIFT_MM)
        x, y, z = position[..., 0], position[..., 1], position[..., 2]
        hit = np.any(position != 0, axis=-1)
        within_x = np.abs(x) <= sx / 2 + tol
        within_y = np.abs(y) <= sy / 2 + tol
        within_z = (z >= -tol) & (z <= sz + tol)
        labels = np.where(hit, ids["backdrop"], ids["none"]).astype(np.uint8)
        on_disc = np.abs(z) < tol  # the only surface at z = 0 outside the cuboid (the table is lower)
        labels[on_disc & ~(within_x & within_y)] = ids["turntable"]
        labels[(np.abs(x - sx / 2) < tol) & within_y & within_z] = ids["+x"]
        labels[(np.abs(x + sx / 2) < tol) & within_y & within_z] = ids["-x"]
        labels[(np.abs(y - sy / 2) < tol) & within_x & within_z] = ids["+y"]
        labels[(np.abs(y + sy / 2) < tol) & within_x & within_z] = ids["-y"]
        labels[(np.abs(z - sz) < tol) & within_x & within_y] = ids["top"]
        return labels

    # -- ground truth ------------------------------------------------------------------------

    def known_lengths(self) -> dict[str, float]:
        sx, sy, sz = self.options.size_mm
        return {"x1": sx, "x2": sx, "y1": sy, "y2": sy, "z1": sz, "z2": sz}

    def truth_points(self) -> TruthPoints:
        """A grid over each visible face, off its edges, with the faces' normals."""
        n = GT_POINTS_PER_FACE
        g = (np.arange(n) + 0.5) / n * 1.9 - 0.95
        a, b = np.meshgrid(g, g)
        pts, parts, normals = [], [], []
        for face in self.faces():
            p = face.centre + a.reshape(-1, 1) * face.u + b.reshape(-1, 1) * face.v
            pts.append(p)
            parts += [face.name] * len(p)
            normals.append(np.repeat(face.normal[None].astype(float), len(p), axis=0))
        return TruthPoints(np.concatenate(pts), tuple(parts), np.concatenate(normals))

    # -- measurement -------------------------------------------------------------------------

    def flatness_columns(self, points: PointTruth, scale: float) -> dict:
        """VDI/VDE 2634-2 flatness measurement error of each visible face (range and RMS of the
        residuals to its least-squares plane, 0.3 % of points left out), in mm (the model scaled
        by ``scale``) and as % of the face's diagonal; ``flatness_max_pct``: the worst face's."""
        row, worst = {}, []
        for face in self.faces():
            sel = points.of(face.name)
            rng = rms = math.nan
            if len(sel) >= MIN_PLANE_POINTS and math.isfinite(scale):
                rng, rms = (scale * v for v in flatness(sel))
            diag = 2 * math.hypot(np.linalg.norm(face.u), np.linalg.norm(face.v))
            row[f"flatness_{face.name}_mm"] = rng
            row[f"flatness_{face.name}_rms_mm"] = rms
            row[f"flatness_{face.name}_pct"] = rng / diag * 100
            row[f"flatness_{face.name}_rms_pct"] = rms / diag * 100
            worst.append(rng / diag * 100)
        finite = [w for w in worst if math.isfinite(w)]
        row["flatness_max_pct"] = max(finite) if finite else math.nan
        return row

    def measure(self, points: PointTruth, known: dict[str, float], reference: str) -> dict:
        """The six lengths from planes fitted to each face's points (units arbitrary)."""
        planes, notes = {}, []
        plane_counts = {}
        for plane, part in PLANE_PARTS.items():
            sel = points.of(part)
            plane_counts[plane] = len(sel)
            if len(sel) < MIN_PLANE_POINTS:
                notes.append(f"{plane}: {len(sel)} points")
                continue
            n, d, _ = fit_plane(sel)
            planes[plane] = (n, d)
        lengths, reasons = cuboid_lengths(planes)
        errors = scaled_percent_errors(lengths, known, reference)
        ref = lengths.get(reference, math.nan)
        scale = known[reference] / ref if ref and math.isfinite(ref) else math.nan
        row: dict = {}
        for name in LENGTH_NAMES:
            row[f"length_{name}_mm"] = scale * lengths[name] if math.isfinite(scale) else math.nan
        for name, e in errors.items():
            row[f"pct_error_{name}"] = e
        row["mean_abs_pct_error"] = mean_abs(errors.values())
        row["reference_length"] = reference
        for plane, count in plane_counts.items():
            row[f"points_{plane}"] = count
        row.update(self.flatness_columns(points, scale))
        why = [f"{name}: {reasons[name]}" for name in LENGTH_NAMES if name in reasons]
        if not math.isfinite(scale):
            why.append(f"reference {reference} unmeasurable")
        row["measure_notes"] = "; ".join(why + ([f"too few points on {', '.join(notes)}"] if notes else []))
        return row
