"""The paper's second subject: a pinned dragonfly specimen with two printed markers on its mount.

Generated from parameters by code (no downloaded asset), in the object frame (mm, z up, the
turntable top at z = 0):

* the mount: a cork-textured block with a white top, and a steel pin rising from its centre;
* two markers printed on the mount's white top, centred at x = -D/2 (marker A) and +D/2
  (marker B): each a square ring of black dots. The dots' rows are the markers' *edges*:
  the outer-edge distance (the normaliser, like the paper's outer edges) is between the two
  outermost rows, the inner-edge distance (the evaluated length) between the two innermost.
  A dot is a blob whose SIFT keypoint sits at its centre, so an edge is measurable from
  reconstructed points alone (a plain white card would give keypoints only at its outline,
  at a scale-dependent offset from the true edge);
* the specimen on the pin: head with two large compound eyes, thorax, a long abdomen of ten
  banded segments, six two-part legs, and four wings (a thin membrane of ``wing_opacity``
  with an opaque dark vein network and a pterostigma), about 70 mm across the wings.

Shapes carry ids whose prefix is their part, so the rig's label pass gives exact part labels.

The measurement (paper Sec. III.C): the inner-edge distance of the two markers scaled by their
outer-edge distance (the normaliser), both from the reconstructed points of the markers' dots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from harness.metrics import fit_plane, percent_error
from harness.options import TEXTURES, Spec, opt
from harness.subjects.base import PointTruth, Subject, SubjectOptions, TruthPoints
from harness.subjects.textures import pattern

BASE_HEIGHT_MM = 5.0
BASE_DEPTH_MM = 28.0
THORAX_Z_MM = 27.0
WING_SPAN_MM = 35.0  # one wing, root to tip (about 70 mm tip to tip)
TURNTABLE_RADIUS_MM = 50.0
MARKER_INSET_FRACTION = 0.18  # dot rows sit this fraction of the side in from the marker's outline
DOTS_PER_SIDE = 5
WHITE = 0.85  # the backdrop's and the mount top's albedo

PARTS = ("marker_a", "marker_b", "mount", "body", "wing")


@dataclass(frozen=True, kw_only=True)
class DragonflyOptions(SubjectOptions):
    """The pinned dragonfly specimen and the two markers printed on its mount."""

    type: str = opt("dragonfly", Spec(str, sweep=False))
    #: Pattern on the body (its fine texture; the eyes' facets and the bands are always there).
    texture: str = opt("speckle", Spec(str, choices=TEXTURES))
    #: Peak-to-peak albedo variation of the body's pattern, 0 to 1.
    texture_contrast: float = opt(0.8, Spec(float, lo=0.0, hi=1.0))
    #: Linear RGB albedo of the body (an Aeshna-like dark green by default).
    body_color: tuple[float, float, float] = opt((0.10, 0.26, 0.16), Spec(float, n=3, lo=0.0, hi=0.98))
    #: 1 keeps body_color; towards 0 the body fades into the white backdrop's albedo, making the
    #: subject harder to separate from it.
    body_contrast: float = opt(1.0, Spec(float, lo=0.0, hi=1.0))
    #: Opacity of the wing membrane between the veins (veins are opaque).
    wing_opacity: float = opt(0.25, Spec(float, lo=0.0, hi=1.0))
    #: Distance between the two markers' centres, and each marker's side.
    marker_distance_mm: float = opt(42.0, Spec(float, lo=5.0, hi=200.0))
    #: The side of each marker's square of dots.
    marker_size_mm: float = opt(14.0, Spec(float, lo=2.0, hi=50.0))


@dataclass(frozen=True)
class MarkerLayout:
    """Where the two markers' dot rows are."""

    centre_a: np.ndarray  # marker centres on the mount top
    centre_b: np.ndarray
    half_ring: float  # distance from a marker's centre to its dot rows
    dot_radius: float
    size: float

    @property
    def outer_mm(self) -> float:
        return float(np.linalg.norm(self.centre_b - self.centre_a) + 2 * self.half_ring)

    @property
    def inner_mm(self) -> float:
        return float(np.linalg.norm(self.centre_b - self.centre_a) - 2 * self.half_ring)

    def dots(self, centre: np.ndarray) -> np.ndarray:
        """Object-frame centres of one marker's dots (the ring, each dot once)."""
        c = np.linspace(-self.half_ring, self.half_ring, DOTS_PER_SIDE)
        pts = {(float(x), float(y)) for x in c for y in (c[0], c[-1])}
        pts |= {(float(x), float(y)) for x in (c[0], c[-1]) for y in c}
        xy = np.array(sorted(pts))
        return np.column_stack([centre[0] + xy[:, 0], centre[1] + xy[:, 1], np.full(len(xy), centre[2])])


def base_length(scene: DragonflyOptions) -> float:
    # Wide margins: the mount's edges (white top on cork) must be far from the markers' rows.
    return scene.marker_distance_mm + scene.marker_size_mm + 16.0


def markers(scene: DragonflyOptions) -> MarkerLayout:
    d, s = scene.marker_distance_mm, scene.marker_size_mm
    z = BASE_HEIGHT_MM + 0.02  # printed on the top, just above it
    h = s / 2 - MARKER_INSET_FRACTION * s
    return MarkerLayout(np.array([-d / 2, 0.0, z]), np.array([d / 2, 0.0, z]), h,
                        0.065 * s, s)


def target_point(scene: DragonflyOptions) -> np.ndarray:
    return np.array([0.0, 0.0, 0.55 * THORAX_Z_MM])


def diagonal_mm(scene: DragonflyOptions) -> float:
    """Size of the subject for relative errors: the diagonal of its bounding box."""
    return float(np.linalg.norm([max(base_length(scene), 48.0), 2 * WING_SPAN_MM, THORAX_Z_MM + 4]))


def body_albedo(scene: DragonflyOptions) -> np.ndarray:
    c = np.asarray(scene.body_color, float)
    return WHITE + scene.body_contrast * (c - WHITE)


# --------------------------------------------------------------------------------------------
# Meshes (Wavefront OBJ with normals and texture coordinates)


def write_obj(path: Path, v: np.ndarray, vt: np.ndarray, vn: np.ndarray | None, faces: np.ndarray) -> None:
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in vt]
    if vn is not None:
        lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in vn]
        lines += [f"f {a + 1}/{a + 1}/{a + 1} {b + 1}/{b + 1}/{b + 1} {c + 1}/{c + 1}/{c + 1}" for a, b, c in faces]
    else:
        lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def ellipsoid(centre, radii, axis=(1.0, 0.0, 0.0), n_u: int = 32, n_v: int = 16):
    """UV-sphere mesh of an ellipsoid whose first radius lies along ``axis``.

    Returns vertices, uvs, normals and triangles; u runs along the axis, v around it.
    """
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    up = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e2 = np.cross(up, axis)
    e2 /= np.linalg.norm(e2)
    e3 = np.cross(axis, e2)
    a, b, c = radii
    verts, uvs, norms = [], [], []
    for i in range(n_u + 1):
        th = math.pi * i / n_u  # 0 at the +axis pole
        for j in range(n_v + 1):
            ph = 2 * math.pi * j / n_v
            local = np.array([math.cos(th), math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph)])
            p = a * local[0] * axis + b * local[1] * e2 + c * local[2] * e3
            n = local[0] / a * axis + local[1] / b * e2 + local[2] / c * e3
            verts.append(np.asarray(centre, float) + p)
            norms.append(n / (np.linalg.norm(n) + 1e-12))
            uvs.append((1 - i / n_u, j / n_v))
    faces = []
    for i in range(n_u):
        for j in range(n_v):
            k = i * (n_v + 1) + j
            faces += [(k, k + n_v + 1, k + 1), (k + 1, k + n_v + 1, k + n_v + 2)]
    return np.array(verts), np.array(uvs), np.array(norms), np.array(faces)


def wing_planform(chord_mm: float, n: int = 40):
    """Wing outline in its own frame: span along +y from 0 to WING_SPAN_MM, chord along x.

    Returns the leading-edge and trailing-edge x at each of ``n + 1`` span stations.
    """
    t = np.linspace(0.0, 1.0, n + 1)
    chord = chord_mm * (0.55 + 0.45 * np.sqrt(np.clip(1 - t ** 2, 0, 1))) * np.where(t > 0.92, np.sqrt(
        np.clip((1 - t) / 0.08, 0, 1)) * 0.9 + 0.1, 1.0)
    return t * WING_SPAN_MM, 0.25 * chord, -0.75 * chord


def wing_mesh(root, side: float, chord_mm: float, sweep_deg: float, dihedral_deg: float):
    """Flat wing mesh from ``root`` out along ``side`` (+1: +y, -1: -y), with planform uvs."""
    y, le, te = wing_planform(chord_mm)
    verts, uvs = [], []
    for k in range(len(y)):
        for x, vv in ((le[k], 1.0), (te[k], 0.0)):
            verts.append((x, y[k]))
            uvs.append((y[k] / WING_SPAN_MM, vv))
    verts = np.array(verts)
    sw, dh = math.radians(sweep_deg), math.radians(dihedral_deg)
    x = verts[:, 0] + verts[:, 1] * math.tan(sw)
    yy = verts[:, 1] * math.cos(dh)
    z = verts[:, 1] * math.sin(dh)
    v3 = np.column_stack([x, side * yy, z]) + np.asarray(root, float)
    faces = []
    for k in range(len(y) - 1):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        faces += [(a, b, c), (c, b, d)]
    return v3, np.array(uvs), None, np.array(faces)


# --------------------------------------------------------------------------------------------
# Textures


def wing_texture(rng: np.random.Generator, opacity: float, size=(160, 640)):
    """(RGB reflectance, opacity) of a wing in planform coordinates (rows: chord, cols: span).

    Longitudinal veins run from the root; cross veins join neighbours at random spacing; the
    pterostigma is a dark cell near the leading edge at the tip.
    """
    h, w = size
    rgb = np.empty((h, w, 3), np.float32)
    rgb[:] = (0.78, 0.80, 0.76)
    alpha = np.full((h, w), opacity, np.float32)
    vein = (0.06, 0.05, 0.04)
    rows = np.array([0.97, 0.86, 0.70, 0.55, 0.40, 0.25, 0.10]) * (h - 1)
    curves = []
    xs = np.arange(w)
    for r in rows:
        wobble = rng.uniform(-0.04, 0.04) * h * np.sin(xs / w * math.pi * rng.uniform(0.5, 1.5))
        curve = np.clip(r + wobble * (xs / w), 0, h - 1)
        curves.append(curve)
        pts = np.column_stack([xs, curve]).astype(np.int32)
        thick = 3 if r > 0.8 * h else 2
        cv2.polylines(rgb, [pts], False, vein, thick)
        cv2.polylines(alpha, [pts], False, 1.0, thick)
    for k in range(len(curves) - 1):
        x = rng.uniform(4, 12)
        while x < w - 2:
            xi = int(x)
            p0 = (xi, int(curves[k][xi]))
            p1 = (min(w - 1, xi + int(rng.integers(-3, 4))), int(curves[k + 1][xi]))
            cv2.line(rgb, p0, p1, vein, 1)
            cv2.line(alpha, p0, p1, 1.0, 1)
            x += rng.uniform(5, 16)
    # Pterostigma: dark, opaque, near the tip on the leading edge.
    x0, x1 = int(0.80 * w), int(0.88 * w)
    cv2.rectangle(rgb, (x0, int(0.88 * h)), (x1, h - 1), (0.12, 0.08, 0.05), -1)
    cv2.rectangle(alpha, (x0, int(0.88 * h)), (x1, h - 1), 1.0, -1)
    # Texture rows run from v = 0 (trailing edge) at the bottom; Mitsuba's v is flipped.
    return np.ascontiguousarray(rgb[::-1]), np.ascontiguousarray(alpha[::-1])


def marker_texture(scene: DragonflyOptions, seed: int, px_per_mm: float = 48.0) -> np.ndarray:
    """White square with the ring of black dots and a random speckle inside it (RGB albedo).

    Identical dots on white would have near-identical SIFT descriptors, which the matcher
    mismatches or its ratio test rejects; so the dots' sizes vary at random (each stays round,
    so its keypoint stays at its centre) and a random speckle fills the inside of the ring
    (never outside it), so every dot's neighbourhood is unique.
    """
    rng = np.random.default_rng(seed)
    lay = markers(scene)
    n = int(round(lay.size * px_per_mm))
    img = np.full((n, n, 3), WHITE, np.float32)
    # A random speckle inside the ring (never outside it, so no feature lies beyond the rows).
    inner = 0.5 * lay.half_ring
    lo, hi = int(round((lay.size / 2 - inner) * px_per_mm)), int(round((lay.size / 2 + inner) * px_per_mm))
    speckle = pattern("speckle", (hi - lo, hi - lo), px_per_mm, 0.8, rng)
    img[lo:hi, lo:hi] = (WHITE * (1 - 0.75 * speckle))[..., None]

    def dot(x, y, r):
        cx = (x + lay.size / 2) * px_per_mm
        cy = (lay.size / 2 - y) * px_per_mm  # image rows go down = -y on the marker
        cv2.circle(img, (int(round(cx * 16)), int(round(cy * 16))), int(round(r * px_per_mm * 16)),
                   (0.03, 0.03, 0.03), -1, lineType=cv2.LINE_AA, shift=4)

    for x, y, _ in lay.dots(np.zeros(3)):
        dot(x, y, lay.dot_radius * rng.uniform(0.75, 1.1))
    return img


def banded(pattern: np.ndarray, colour: np.ndarray, bands: int, light: float, contrast: float) -> np.ndarray:
    """Albedo map along a body segment: the colour modulated by a pattern and light bands."""
    h, w = pattern.shape
    u = np.linspace(0, 1, h)[:, None]
    band = np.clip(np.cos(2 * math.pi * bands * u) * 3 - 2, 0, 1) if bands else np.zeros_like(u)  # light rings
    base = colour[None, None, :] * (1 - contrast / 2 + contrast * pattern[..., None])
    ring = np.array([light, light, 0.6 * light], np.float32)
    out = base * (1 - band[..., None]) + ring * band[..., None]
    return np.clip(out, 0, 0.95).astype(np.float32)


# --------------------------------------------------------------------------------------------
# The scene


def shapes(scene: DragonflyOptions, mi, folder: Path, bitmap) -> tuple[dict, dict]:
    """Mitsuba shape dicts of the mount, markers and specimen (ids prefixed by their part),
    with the wings opaque, and each wing's opacity map (see :meth:`Dragonfly.render`).

    Its patterns come from a generator of its own seeded by ``texture_seed`` (not the rig's), so
    the turntable's pattern is the same with and without the specimen."""
    rng = np.random.default_rng(scene.texture_seed)
    body = body_albedo(scene)
    d: dict = {}

    def diffuse(tex):
        return {"type": "diffuse", "reflectance": bitmap(tex)}

    def rgb(value):
        return {"type": "diffuse", "reflectance": {"type": "rgb", "value": [float(x) for x in value]}}

    # Mount: cork sides, white top; the pin.
    L = base_length(scene)
    cork = pattern("speckle", (256, 256), 6.0, 1.2, rng)
    cork_rgb = np.clip((0.55 - 0.25 + 0.5 * cork)[..., None] * np.array([0.75, 0.55, 0.35], np.float32), 0, 0.95)
    d["mount_block"] = {"type": "cube", "bsdf": diffuse(cork_rgb.astype(np.float32)),
                        "to_world": mi.ScalarTransform4f().translate([0, 0, BASE_HEIGHT_MM / 2]).scale(
                            [L / 2, BASE_DEPTH_MM / 2, BASE_HEIGHT_MM / 2 - 0.01])}
    d["mount_top"] = {"type": "rectangle", "bsdf": rgb([WHITE] * 3),
                      "to_world": mi.ScalarTransform4f().translate([0, 0, BASE_HEIGHT_MM]).scale(
                          [L / 2, BASE_DEPTH_MM / 2, 1])}
    d["mount_pin"] = {"type": "cylinder", "p0": [0, 0, BASE_HEIGHT_MM], "p1": [0, 0, THORAX_Z_MM - 2],
                      "radius": 0.35, "bsdf": rgb([0.25, 0.25, 0.27])}
    lay = markers(scene)
    for k, (name, centre) in enumerate((("marker_a", lay.centre_a), ("marker_b", lay.centre_b))):
        tex = marker_texture(scene, seed=1000 * scene.texture_seed + k)
        d[name] = {"type": "rectangle", "bsdf": diffuse(tex),
                   "to_world": mi.ScalarTransform4f().translate(centre.tolist()).scale(
                       [lay.size / 2, lay.size / 2, 1])}

    # Specimen.
    z = THORAX_Z_MM
    meshes = {}
    fine = pattern(scene.texture, (128, 256), 8.0, scene.texture_scale_mm, rng)
    meshes["body_thorax"] = (ellipsoid([0, 0, z], (5.2, 3.4, 4.0)), banded(fine, body, 0, 0.6, scene.texture_contrast))
    meshes["body_head"] = (ellipsoid([6.4, 0, z + 0.6], (1.8, 3.0, 2.4)), banded(fine, body * 0.8, 0, 0.5,
                                                                                    scene.texture_contrast))
    eye = WHITE + scene.body_contrast * (np.array([0.16, 0.20, 0.10]) - WHITE)
    facets = pattern("noise", (128, 256), 16.0, 0.2, rng)
    for side in (-1, 1):
        meshes[f"body_eye_{'lr'[side > 0]}"] = (ellipsoid([7.2, side * 2.0, z + 1.4], (2.3, 2.4, 2.4)),
                                                banded(facets, eye, 0, 0.5, 0.6))
    x = -4.2
    for k in range(10):
        length = 3.6 - 0.08 * k
        r = 1.55 - 0.05 * k if k > 1 else 1.9
        cx = x - length / 2
        meshes[f"body_abdomen_{k}"] = (ellipsoid([cx, 0, z - 0.15 * k], (0.62 * length, r, r * 1.05),
                                                 axis=(1, 0, 0.04)),
                                       banded(fine, body, 1, 0.55, scene.texture_contrast))
        x -= length
    meshes["body_appendage"] = (ellipsoid([x - 0.6, 0, z - 1.6], (1.0, 0.5, 0.5)), banded(fine, body * 0.6, 0, 0.4, 0))
    for name, ((v, vt, vn, f), tex_map) in meshes.items():
        path = folder / f"{name}.obj"
        write_obj(path, v, vt, vn, f)
        d[name] = {"type": "obj", "filename": str(path), "bsdf": diffuse(tex_map)}
    # Legs: femur and tibia on each side, from under the thorax down and out.
    leg = rgb(body * 0.5)
    for i, xo in enumerate((2.5, 0.5, -1.5)):
        for side in (-1, 1):
            hip = np.array([xo, side * 1.2, z - 3.2])
            knee = hip + np.array([1.5 - i, side * 4.5, -3.0])
            foot = knee + np.array([1.0 - i, side * 2.5, -4.0])
            d[f"body_leg_{i}{'lr'[side > 0]}_a"] = {"type": "cylinder", "p0": hip.tolist(), "p1": knee.tolist(),
                                                    "radius": 0.32, "bsdf": leg}
            d[f"body_leg_{i}{'lr'[side > 0]}_b"] = {"type": "cylinder", "p0": knee.tolist(), "p1": foot.tolist(),
                                                    "radius": 0.22, "bsdf": leg}
    # Wings: fore and hind on each side, from the top of the thorax.
    opacity = {}
    # The hind wings sit 0.3 mm below the fore wings: where they overlap near the body, coplanar
    # membranes made the hit (and so a few pixels) depend on the ray tracer's traversal order.
    for name, xo, chord, sweep, root_dz in (("fore", 1.8, 8.5, 2.0, 3.0), ("hind", -1.6, 10.5, -4.0, 2.7)):
        col, alpha = wing_texture(rng, scene.wing_opacity)
        for side in (-1, 1):
            v, vt, vn, f = wing_mesh([xo, side * 1.5, z + root_dz], side, chord, sweep, 4.0)
            key = f"wing_{name}_{'lr'[side > 0]}"
            path = folder / f"{key}.obj"
            write_obj(path, v, vt, vn, f)
            d[key] = {"type": "obj", "filename": str(path), "face_normals": True,
                      "bsdf": {"type": "twosided", "bsdf": diffuse(col)}}
            opacity[key] = alpha
    return d, opacity


def ground_truth_points(scene: DragonflyOptions, per_mm2: float = 0.6, seed: int = 0):
    """Object-frame points for the ground-truth model, with part names: every marker dot's
    centre (where a feature on a dot is) and a sample of the mount's cork sides."""
    rng = np.random.default_rng(seed)
    lay = markers(scene)
    pts, parts = [], []
    for name, centre in (("marker_a", lay.centre_a), ("marker_b", lay.centre_b)):
        dots = lay.dots(centre)
        pts.append(dots)
        parts += [name] * len(dots)
    L = base_length(scene)
    n = int(L * BASE_DEPTH_MM * per_mm2)
    # Mount sides (cork): points on the two long faces.
    x = rng.uniform(-L / 2 * 0.95, L / 2 * 0.95, n)
    zz = rng.uniform(0.1 * BASE_HEIGHT_MM, 0.9 * BASE_HEIGHT_MM, n)
    yy = np.where(rng.random(n) < 0.5, -BASE_DEPTH_MM / 2, BASE_DEPTH_MM / 2)
    pts.append(np.column_stack([x, yy, zz]))
    parts += ["mount"] * n
    return np.concatenate(pts), parts


# --------------------------------------------------------------------------------------------
# Measurement


def _row_edge(t: np.ndarray, high: bool, window: float, support: int) -> float:
    """The coordinate of the outermost row of points along ``t`` (the highest with ``high``):
    the median of the outermost run of at least ``support`` points within ``window`` x their
    extent, so an isolated stray beyond it is skipped and a row with a missing dot is still found."""
    t = np.sort(-t if high else t)
    w = window * (t[-1] - t[0])
    for i in range(len(t)):
        run = t[(t >= t[i]) & (t <= t[i] + w)]
        if len(run) >= min(support, len(t)):
            return float(-np.median(run) if high else np.median(run))
    return float(-t[0] if high else t[0])


def _ring_centre(p: np.ndarray, u: np.ndarray, window: float, support: int) -> np.ndarray:
    """A ring of dots' centre in its plane: the midpoint of its outer rows along ``u`` and across it."""
    v = np.array([-u[1], u[0]])
    tu, tv = p @ u, p @ v
    return (0.5 * (_row_edge(tu, False, window, support) + _row_edge(tu, True, window, support)) * u
            + 0.5 * (_row_edge(tv, False, window, support) + _row_edge(tv, True, window, support)) * v)


def marker_edges(a: np.ndarray, b: np.ndarray, window: float = 0.08, support: int = 3,
                 ring_ratio: float | None = None, tolerance: float = 0.25) -> tuple[float, float, dict]:
    """Inner- and outer-edge distances between two planar markers from their points (any units).

    Both markers' points are fitted by one robust plane; the marker axis is the in-plane
    direction from marker A's ring centre to B's (each the midpoint of its rows, both ways,
    refined from the medians). Along it, each marker's edge rows are
    its extreme points: an edge is the median coordinate of the outermost run of at least
    ``support`` points lying within ``window`` x that marker's extent, which picks the row of
    dots there, is robust to a missing dot, and skips an isolated mis-triangulated stray
    beyond the row. With the printed design's ``ring_ratio`` = (outer - inner) / (outer + inner)
    (row spacing over centre distance), ``details["resolved"]`` says whether the measured
    ratio is within ``tolerance`` of it: a plausibility gate only (it never enters the value);
    when the dots were not reconstructed the rows found are the speckle's and it fails.
    Returns ``(inner, outer, details)``.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 3 or len(b) < 3:
        raise ValueError(f"each marker needs at least 3 points, got {len(a)} and {len(b)}")
    n, _, inliers = fit_plane(np.concatenate([a, b]))
    a, b = a[inliers[:len(a)]], b[inliers[len(a):]]  # off-plane points are mis-triangulated
    # In-plane coordinates: e1 roughly from A to B, e2 across.
    d = np.median(b, axis=0) - np.median(a, axis=0)
    e1 = d - (d @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    pa, pb = np.c_[a @ e1, a @ e2], np.c_[b @ e1, b @ e2]

    def edge(t: np.ndarray, high: bool) -> float:
        return _row_edge(t, high, window, support)

    def centre(p: np.ndarray, u: np.ndarray) -> np.ndarray:
        return _ring_centre(p, u, window, support)

    # The axis joins the two rings' centres (midpoints of their rows both ways), refined twice
    # from the first guess; rows are then located along it.
    u = np.array([1.0, 0.0])
    for _ in range(3):
        u = centre(pb, u) - centre(pa, u)
        u /= np.linalg.norm(u)
    ta, tb = pa @ u, pb @ u
    a_in, a_out, b_in, b_out = edge(ta, True), edge(ta, False), edge(tb, False), edge(tb, True)
    axis = u[0] * e1 + u[1] * e2
    inner, outer = b_in - a_in, b_out - a_out
    resolved = True
    if ring_ratio is not None:
        # Each ring's row spacing against the centre distance, both from the points, beside the
        # printed design's: when the dots were not reconstructed the "rows" found are the
        # speckle's edges, about half as far apart.
        measured = (outer - inner) / (outer + inner)
        resolved = abs(measured / ring_ratio - 1) <= tolerance
    return inner, outer, {"axis": axis, "normal": n, "resolved": resolved}


def measure_markers(points: PointTruth, known: dict[str, float]) -> dict:
    """The dragonfly scene's lengths: inner-edge distance scaled by the outer-edge distance.

    As in the paper, the outer distance is the normaliser (it gets no error of its own) and
    the inner distance is the evaluated length: ``pct_error_inner`` is Eq. 6 on it.
    """
    a, b = points.of("marker_a"), points.of("marker_b")
    row = {"length_inner_mm": math.nan, "length_outer_mm": math.nan, "pct_error_inner": math.nan,
           "mean_abs_pct_error": math.nan, "reference_length": "outer",
           "points_marker_a": len(a), "points_marker_b": len(b), "measure_notes": ""}
    if len(a) < 6 or len(b) < 6:
        row["measure_notes"] = f"too few points on the markers: A {len(a)}, B {len(b)}"
        return row
    design = (known["outer"] - known["inner"]) / (known["outer"] + known["inner"])
    inner, outer, details = marker_edges(a, b, ring_ratio=design)
    if not details["resolved"]:
        row["measure_notes"] = (f"marker rows not resolved (A {len(a)}, B {len(b)} points): the ring spacing "
                                f"found is over 25 % off the printed design's, so the dots were not reconstructed")
        return row
    scale = known["outer"] / outer
    row["length_inner_mm"], row["length_outer_mm"] = scale * inner, known["outer"]
    row["pct_error_inner"] = percent_error(known["inner"], scale * inner)
    row["mean_abs_pct_error"] = abs(row["pct_error_inner"])
    return row


# --------------------------------------------------------------------------------------------
# The subject


class Dragonfly(Subject):
    """The paper's pinned dragonfly with two printed markers on its mount."""

    name = "dragonfly"
    Options = DragonflyOptions
    #: Bumped whenever the generated specimen or markers change (2: hind wings 0.3 mm lower, so
    #: renders are reproducible to the bit).
    VERSION = 2
    parts = PARTS
    references = ("outer",)

    @classmethod
    def check(cls, options: DragonflyOptions) -> list[tuple[str, str]]:
        if options.marker_size_mm >= 0.8 * options.marker_distance_mm:
            return [("scene.marker_size_mm", f"{options.marker_size_mm:g} must be under 0.8 x marker_distance_mm "
                                             f"({options.marker_distance_mm:g}) so the markers' inner edges stay apart")]
        return []

    def turntable_radius_mm(self) -> float:
        return TURNTABLE_RADIUS_MM

    def look_at_mm(self) -> np.ndarray:
        return target_point(self.options)

    def diagonal_mm(self) -> float:
        return diagonal_mm(self.options)

    def footprint_radius_mm(self) -> float:
        return math.hypot(base_length(self.options) / 2, BASE_DEPTH_MM / 2) + 3.0

    def shapes(self, ctx) -> dict[str, dict]:
        d, self._opacity = shapes(self.options, ctx.mi, ctx.folder, ctx.bitmap)
        return d

    def opacity(self) -> dict[str, np.ndarray]:
        return self._opacity

    def render(self, view):
        """The wing membranes are semi-transparent. Mitsuba's direct integrator stops at the first
        surface, and a path tracer that passes through them also adds indirect light whose Monte
        Carlo grain would swamp the sensor model. So a view is composited from two noise-free
        direct renders: with the wings opaque (A) and without them (B), as
        ``alpha * A + (1 - alpha) * B`` on the wings (alpha from their opacity map at each pixel
        centre), and with the membrane's mean opacity as the strength of their shadows elsewhere.
        Antialiased wing edges blend as rendered."""
        rgb = view.radiance(view.load())
        rgb_b = view.radiance(view.load(omit=("wing",)))
        position, labels, alpha = view.labelled()
        on_wing = (labels == view.part_ids["wing"])[..., None]
        a = np.where(on_wing, alpha[..., None], self.options.wing_opacity)
        return (a * rgb + (1 - a) * rgb_b).astype(np.float32), position, labels

    def known_lengths(self) -> dict[str, float]:
        lay = markers(self.options)
        return {"outer": lay.outer_mm, "inner": lay.inner_mm}

    def truth_points(self) -> TruthPoints:
        X, parts = ground_truth_points(self.options)
        return TruthPoints(X, tuple(parts))

    def measure(self, points: PointTruth, known: dict[str, float], reference: str) -> dict:
        return measure_markers(points, known)
