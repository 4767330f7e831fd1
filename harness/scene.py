"""The turntable rig in Mitsuba 3: a textured calibration cuboid on a rotating disc.

Everything is expressed in the object frame (millimetres; z up along the turntable axis; the
cuboid's bottom face on the disc at z = 0, centred on the axis). Turning the table by angle
theta is rendered as the equivalent motion of everything that stays fixed on a real rig
(camera, light, white backdrop on three sides, the table top) by -theta about the axis, so
Mitsuba's world frame *is* the object frame and its position AOV gives object-frame positions.

:func:`render_view` returns the linear radiance and the per-pixel object-frame position of one
view; :func:`label_parts` turns positions into part labels. Sensor effects (exposure,
distortion, noise) are applied afterwards by :mod:`harness.capture`, so they can vary per seed
without re-rendering.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .config import CaptureOptions, SceneOptions
from .geometry import Camera, look_at, rotation_z

#: Part labels stored in the label maps, by value (1-5: cuboid faces; 8-12: dragonfly scene).
PARTS = {0: "none", 1: "+x", 2: "-x", 3: "+y", 4: "-y", 5: "top", 6: "turntable", 7: "backdrop",
         8: "marker_a", 9: "marker_b", 10: "mount", 11: "body", 12: "wing"}
PART_IDS = {name: i for i, name in PARTS.items()}
FACE_NAMES = ("+x", "-x", "+y", "-y", "top")

TABLE_DEPTH_MM = 10.0


def turntable_radius(scene: SceneOptions) -> float:
    if scene.type == "dragonfly":
        from .dragonfly import TURNTABLE_RADIUS_MM

        return TURNTABLE_RADIUS_MM
    sx, sy, _ = scene.size_mm
    return 0.6 * math.hypot(sx, sy) + 5.0


def target_point(scene: SceneOptions) -> np.ndarray:
    """The point the camera looks at (on the turntable axis)."""
    if scene.type == "dragonfly":
        from .dragonfly import target_point as dragonfly_target

        return dragonfly_target(scene)
    return np.array([0.0, 0.0, scene.size_mm[2] / 2.0])


def camera_pose(scene: SceneOptions, capture: CaptureOptions, angle_deg: float):
    """``(R, t)`` (cam_from_object) of the fixed camera after the table turned ``angle_deg``."""
    e = math.radians(capture.elevation_deg)
    target = target_point(scene)
    eye0 = target + capture.distance_mm * np.array([0.0, -math.cos(e), math.sin(e)])
    eye = rotation_z(-angle_deg) @ eye0
    return look_at(eye, target)


def intrinsics(capture: CaptureOptions) -> Camera:
    w, h = capture.resolution
    return Camera.from_fov(w, h, capture.fov_deg, capture.k1)


# --------------------------------------------------------------------------------------------
# Procedural textures


def pattern(kind: str, shape: tuple[int, int], px_per_mm: float, scale_mm: float,
            rng: np.random.Generator) -> np.ndarray:
    """A texture pattern in [0, 1] of ``shape`` (rows, cols).

    ``speckle``: blobs of about ``scale_mm`` (thresholded smoothed noise, soft edges) as used for
    digital image correlation; ``noise``: band-limited noise with octaves from ``scale_mm`` up.
    ``plain``: constant 0.5.
    """
    if kind == "plain":
        return np.full(shape, 0.5, np.float32)
    sigma = max(0.5, 0.35 * scale_mm * px_per_mm)
    if kind == "speckle":
        field = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)
        field /= field.std() + 1e-12
        edge = 0.15  # soft edge width, in units of the field's standard deviation
        return np.clip(0.5 + field / (2 * edge), 0.0, 1.0)
    if kind == "noise":
        out = np.zeros(shape, np.float32)
        for octave in range(4):
            g = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0),
                                 sigma * 2 ** octave)
            out += (g / (g.std() + 1e-12)) * 0.6 ** octave
        out = (out - out.min()) / (out.max() - out.min() + 1e-12)
        return out
    raise ValueError(f"unknown texture {kind!r}")


def _albedo_map(p: np.ndarray, mean: float, contrast: float, tint) -> np.ndarray:
    a = mean * (1.0 - contrast / 2.0 + contrast * p)
    rgb = np.clip(a[..., None] * np.asarray(tint, np.float32), 0.0, 0.98)
    return rgb.astype(np.float32)


@dataclass(frozen=True)
class Face:
    """A planar face: centre, half-extent vectors along u and v, outward normal."""

    name: str
    centre: np.ndarray
    u: np.ndarray
    v: np.ndarray
    normal: np.ndarray


def cuboid_faces(scene: SceneOptions) -> list[Face]:
    """The five visible faces of the cuboid (the bottom lies on the turntable)."""
    sx, sy, sz = scene.size_mm
    X, Y, Z = np.eye(3)
    return [
        Face("+x", np.array([sx / 2, 0, sz / 2]), Y * sy / 2, Z * sz / 2, X),
        Face("-x", np.array([-sx / 2, 0, sz / 2]), -Y * sy / 2, Z * sz / 2, -X),
        Face("+y", np.array([0, sy / 2, sz / 2]), -X * sx / 2, Z * sz / 2, Y),
        Face("-y", np.array([0, -sy / 2, sz / 2]), X * sx / 2, Z * sz / 2, -Y),
        Face("top", np.array([0, 0, sz]), X * sx / 2, Y * sy / 2, Z),
    ]


def _face_matrix(face: Face) -> list[list[float]]:
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = face.u, face.v, face.normal, face.centre
    return m.tolist()


def _disc_obj(path: Path, radius: float, segments: int = 96) -> None:
    """A flat disc mesh at z = 0 with planar texture coordinates (Mitsuba's disk is polar)."""
    lines = ["v 0 0 0", "vt 0.5 0.5", "vn 0 0 1"]
    for i in range(segments):
        a = 2 * math.pi * i / segments
        x, y = radius * math.cos(a), radius * math.sin(a)
        lines.append(f"v {x:.6f} {y:.6f} 0")
        lines.append(f"vt {0.5 + x / (2 * radius):.6f} {0.5 + y / (2 * radius):.6f}")
    for i in range(segments):
        a, b = i + 2, (i + 1) % segments + 2
        lines.append(f"f 1/1/1 {a}/{a}/1 {b}/{b}/1")
    path.write_text("\n".join(lines) + "\n")


def _rig_matrix(angle_deg: float, local: np.ndarray) -> list[list[float]]:
    """Object-frame matrix of something fixed on the rig, given in the rig frame (angle 0)."""
    m = np.eye(4)
    m[:3, :3] = rotation_z(-angle_deg)
    return (m @ local).tolist()


def _rect(centre, u, v, normal) -> np.ndarray:
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u, v, normal, centre
    return m


# --------------------------------------------------------------------------------------------
# Rendering


class Renderer:
    """Builds the rig once per (scene, capture) and renders any turntable angle."""

    def __init__(self, scene: SceneOptions, capture: CaptureOptions):
        from .variant import mitsuba

        self.mi = mitsuba()
        self.scene = scene
        self.capture = capture
        self._tmp = tempfile.TemporaryDirectory(prefix="harness-scene-")
        self._textures = self._make_textures()
        self._disc_path = Path(self._tmp.name) / "disc.obj"
        _disc_obj(self._disc_path, turntable_radius(scene))

    def close(self) -> None:
        self._tmp.cleanup()

    def _make_textures(self) -> dict[str, np.ndarray]:
        s = self.scene
        rng = np.random.default_rng(s.texture_seed)
        px_per_mm = max(6.0, 4.0 / s.texture_scale_mm)
        tex = {}
        for face in cuboid_faces(s) if s.type == "cuboid" else []:
            w_mm, h_mm = 2 * np.linalg.norm(face.u), 2 * np.linalg.norm(face.v)
            shape = (min(2048, int(h_mm * px_per_mm)), min(2048, int(w_mm * px_per_mm)))
            p = pattern(s.texture, shape, px_per_mm, s.texture_scale_mm, rng)
            tex[face.name] = _albedo_map(p, s.albedo, s.texture_contrast, (1.0, 0.95, 0.85))
        r = turntable_radius(s)
        n = min(2048, int(2 * r * px_per_mm))
        p = pattern(s.turntable_texture, (n, n), px_per_mm, s.texture_scale_mm * 1.5, rng)
        tex["turntable"] = _albedo_map(p, 0.3, 0.9 if s.turntable_texture != "plain" else 0.0,
                                       (0.9, 0.95, 1.0))
        return tex

    def _bitmap(self, name_or_array) -> dict:
        data = self._textures[name_or_array] if isinstance(name_or_array, str) else name_or_array
        return {"type": "bitmap", "bitmap": self.mi.Bitmap(data), "raw": data.ndim == 2,
                "filter_type": "bilinear", "wrap_mode": "clamp"}

    def scene_dict(self, angle_deg: float, wings: bool = True) -> dict:
        s, c = self.scene, self.capture
        w, h = c.resolution
        R, t = camera_pose(s, c, angle_deg)
        world_from_cam = np.eye(4)
        world_from_cam[:3, :3] = R.T @ np.diag([-1.0, -1.0, 1.0])  # Mitsuba: x left, y up
        world_from_cam[:3, 3] = -R.T @ t
        to_world = self.mi.ScalarTransform4f(world_from_cam.tolist())
        film = {"type": "hdrfilm", "width": w, "height": h, "pixel_format": "rgb",
                # Box: each sample lands in one pixel only (see _radiance on determinism).
                "rfilter": {"type": "box"}}
        if c.aperture_mm > 0:
            focus = c.focus_mm if c.focus_mm is not None else c.distance_mm
            sensor = {"type": "thinlens", "aperture_radius": c.aperture_mm,
                      "focus_distance": focus}
        else:
            sensor = {"type": "perspective"}
        sensor.update({"fov": c.fov_deg, "fov_axis": "x", "to_world": to_world,
                       "near_clip": 1.0, "far_clip": 1e5, "film": film,
                       # A different sampler seed per view: with one seed, the Monte Carlo noise on the
                       # static backdrop repeats exactly and matches as a stationary watermark.
                       "sampler": {"type": "independent", "sample_count": c.spp,
                                   "seed": int(round(angle_deg * 1000)) % 2**31}})
        aov_sensor = {"type": "perspective", "fov": c.fov_deg, "fov_axis": "x",
                      "to_world": to_world, "near_clip": 1.0, "far_clip": 1e5,
                      "film": {"type": "hdrfilm", "width": w, "height": h,
                               "rfilter": {"type": "box"}},
                      "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}}

        sx, sy, sz = s.size_mm
        big = 6.0 * max(sx, sy, sz) + 2.0 * c.distance_mm
        wall = 2.5 * turntable_radius(s)
        white = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.85, 0.85, 0.85]}}
        X, Y, Z = np.eye(3)
        d = {
            "type": "scene",
            "integrator": {"type": "direct"},
            "sensor": sensor,
            "aov_sensor": aov_sensor,
            "turntable": {"type": "obj", "filename": str(self._disc_path),
                          "bsdf": {"type": "diffuse", "reflectance": self._bitmap("turntable")}},
            "turntable_side": {"type": "cylinder", "p0": [0, 0, -TABLE_DEPTH_MM], "p1": [0, 0, 0],
                               "radius": turntable_radius(s),
                               "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.2, 0.2, 0.2]}}},
            # Fixed on the rig: a white table top, the backdrop behind and on both sides.
            "table": {"type": "rectangle", "bsdf": white, "to_world": self.mi.ScalarTransform4f(
                _rig_matrix(angle_deg, _rect([0, 0, -TABLE_DEPTH_MM], X * big, Y * big, Z)))},
            "back": {"type": "rectangle", "bsdf": white, "to_world": self.mi.ScalarTransform4f(
                _rig_matrix(angle_deg, _rect([0, wall, big / 2 - TABLE_DEPTH_MM], X * big, Z * big / 2, -Y)))},
            "left": {"type": "rectangle", "bsdf": white, "to_world": self.mi.ScalarTransform4f(
                _rig_matrix(angle_deg, _rect([-wall, 0, big / 2 - TABLE_DEPTH_MM], Y * big, Z * big / 2, X)))},
            "right": {"type": "rectangle", "bsdf": white, "to_world": self.mi.ScalarTransform4f(
                _rig_matrix(angle_deg, _rect([wall, 0, big / 2 - TABLE_DEPTH_MM], -Y * big, Z * big / 2, -X)))},
            # Light: one point lamp just above the lens, as a ring light on a macro rig.
            # A single lamp is sampled exactly, so the render carries no Monte Carlo noise
            # (with several lamps or an environment, Mitsuba picks one per sample and partial
            # shadowing turns into grain that would swamp the sensor model); and every face
            # the camera sees is lit.
            "lamp": {"type": "point", "position": (-R.T @ t + np.array([0.0, 0.0, 0.08 * c.distance_mm])).tolist(),
                     "intensity": {"type": "rgb", "value": [2.5 * c.distance_mm ** 2] * 3}},
        }
        if s.type == "dragonfly":
            from .dragonfly import shapes

            if not hasattr(self, "_specimen"):  # meshes and textures once per renderer
                self._specimen, self._wing_opacity = shapes(s, self.mi, Path(self._tmp.name), self._bitmap)
            d.update({k: v for k, v in self._specimen.items() if wings or not k.startswith("wing")})
        for face in cuboid_faces(s) if s.type == "cuboid" else []:
            d[f"face_{face.name}"] = {
                "type": "rectangle",
                "to_world": self.mi.ScalarTransform4f(_face_matrix(face)),
                "bsdf": {"type": "diffuse", "reflectance": self._bitmap(face.name)},
            }
        return d

    def _radiance(self, scene, angle_deg: float) -> np.ndarray:
        """The camera's radiance at ``spp`` samples per pixel, reproducible to the bit.

        One multi-sample render accumulates a pixel's samples with parallel atomic adds whose
        order (and so rounding) varies from run to run; after quantisation a few pixels then
        differ, and so do SIFT keypoints and the final numbers. So each pass renders one sample
        per pixel with a box filter (no two samples meet in a pixel) from its own seed, and
        the passes are averaged here in a fixed order.
        """
        mi = self.mi
        base = int(round(angle_deg * 1000)) % 2**20 * 1024
        total = None
        for k in range(self.capture.spp):
            img = np.array(mi.render(scene, sensor=scene.sensors()[0], spp=1, seed=base + k), dtype=np.float64)
            total = img[..., :3] if total is None else total + img[..., :3]
        return (total / self.capture.spp).astype(np.float32)

    def render(self, angle_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Linear RGB radiance ``(H, W, 3) float32``, object-frame position ``(H, W, 3)`` and
        part labels ``(H, W) uint8`` (see :data:`PARTS`).

        Pixels that see nothing have position (0, 0, 0); the position render is a pinhole
        with one sample at each pixel centre, so positions are exact, never blends. Labels come
        from the shape hit at the pixel centre (an albedo-coded pass) for the dragonfly scene,
        from the position for the cuboid.
        """
        mi = self.mi
        scene = mi.load_dict(self.scene_dict(angle_deg))
        sensors = scene.sensors()
        rgb = self._radiance(scene, angle_deg)
        if self.scene.type != "dragonfly":
            aov = mi.load_dict({"type": "aov", "aovs": "pos:position"})
            pos = np.array(mi.render(scene, sensor=sensors[1], integrator=aov), dtype=np.float32)[..., -3:]
            return rgb, pos, label_parts(pos, self.scene)
        # The wing membranes are semi-transparent. Mitsuba's direct integrator stops at the first
        # surface, and a path tracer that passes through them also adds indirect light whose
        # Monte Carlo grain would swamp the sensor model. So the views are composited from two
        # noise-free direct renders: with the wings opaque (A, above) and without them (B), as
        # alpha * A + (1 - alpha) * B on the wings (alpha from their opacity map), and with the
        # membrane's mean opacity as the strength of their shadows elsewhere.
        plain = mi.load_dict(self.scene_dict(angle_deg, wings=False))
        rgb_b = self._radiance(plain, angle_deg)
        # Labels and opacity: the same geometry with every shape's BSDF a plain diffuse whose
        # albedo codes its part id (red) and, on the wings, the opacity (green), read back by
        # the albedo AOV at pixel centres: exact, and the wings count wherever their membrane is.
        coded = mi.load_dict(_label_scene(self.scene_dict(angle_deg), self._wing_opacity, self._bitmap))
        aov = mi.load_dict({"type": "aov", "aovs": "pos:position,alb:albedo"})
        out = np.array(mi.render(coded, sensor=coded.sensors()[1], integrator=aov), dtype=np.float32)
        pos = out[..., :3]
        labels = np.rint(out[..., 3] * 255.0).astype(np.uint8)
        labels[~np.any(pos != 0, axis=-1)] = PART_IDS["none"]
        alpha = np.clip(out[..., 4], 0.0, 1.0)
        # The composite is at pixel centres' labels; antialiased wing edges blend as rendered.
        on_wing = (labels == PART_IDS["wing"])[..., None]
        a = np.where(on_wing, alpha[..., None], self.scene.wing_opacity)
        return (a * rgb + (1 - a) * rgb_b).astype(np.float32), pos, labels


def _shape_part(shape_id: str) -> int:
    from .dragonfly import SHAPE_PARTS

    if shape_id.startswith("turntable"):
        return PART_IDS["turntable"]
    for prefix, part in SHAPE_PARTS.items():
        if shape_id.startswith(prefix):
            return PART_IDS[part]
    return PART_IDS["backdrop"]


def _label_scene(d: dict, wing_opacity: dict, bitmap) -> dict:
    out = {}
    for key, value in d.items():
        if isinstance(value, dict) and "bsdf" in value:
            pid = _shape_part(key) / 255.0
            if key in wing_opacity:
                alpha = wing_opacity[key]
                code = np.stack([np.full_like(alpha, pid), alpha, np.zeros_like(alpha)], axis=-1)
                reflectance = dict(bitmap(code), raw=True, filter_type="nearest")
            else:
                reflectance = {"type": "rgb", "value": [pid, 0.0, 0.0]}
            value = dict(value, bsdf={"type": "diffuse", "reflectance": reflectance})
        out[key] = value
    return out


def label_parts(position: np.ndarray, scene: SceneOptions) -> np.ndarray:
    """Part label (see :data:`PARTS`) of every pixel from its object-frame position."""
    sx, sy, sz = scene.size_mm
    tol = 1e-3 * max(sx, sy, sz)
    x, y, z = position[..., 0], position[..., 1], position[..., 2]
    hit = np.any(position != 0, axis=-1)
    within_x = np.abs(x) <= sx / 2 + tol
    within_y = np.abs(y) <= sy / 2 + tol
    within_z = (z >= -tol) & (z <= sz + tol)
    labels = np.where(hit, PART_IDS["backdrop"], PART_IDS["none"]).astype(np.uint8)
    on_disc = (np.abs(z) < tol) & (x * x + y * y <= (turntable_radius(scene) + tol) ** 2)
    labels[on_disc & ~(within_x & within_y)] = PART_IDS["turntable"]
    labels[(np.abs(x - sx / 2) < tol) & within_y & within_z] = PART_IDS["+x"]
    labels[(np.abs(x + sx / 2) < tol) & within_y & within_z] = PART_IDS["-x"]
    labels[(np.abs(y - sy / 2) < tol) & within_x & within_z] = PART_IDS["+y"]
    labels[(np.abs(y + sy / 2) < tol) & within_x & within_z] = PART_IDS["-y"]
    labels[(np.abs(z - sz) < tol) & within_x & within_y] = PART_IDS["top"]
    return labels
