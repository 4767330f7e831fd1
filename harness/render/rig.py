"""The turntable rig in Mitsuba 3: camera, turntable disc, white table top and backdrop, lamp.

Everything is expressed in the object frame (millimetres; z up along the turntable axis; the
turntable's top at z = 0). Turning the table by angle theta is rendered as the equivalent motion
of everything that stays fixed on a real rig (camera, lamp, the white backdrop on three sides,
the table top) by -theta about the axis, so Mitsuba's world frame *is* the object frame and its
position AOV gives object-frame positions.

The rig knows nothing of subjects beyond :class:`harness.subjects.Subject`'s interface: the
subject's shapes stand on the disc, its size sets the disc's radius and where the camera looks,
and its :meth:`~harness.subjects.Subject.render` turns a :class:`View` into radiance, positions
and part labels. Sensor effects (exposure, distortion, noise) are applied afterwards by
:mod:`harness.render.capture`, so they can vary per seed without re-rendering.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from harness.geometry import Camera, look_at, rotation_z
from harness.options import CaptureOptions
from harness.render.lights import LAMP_IRRADIANCE, softboxes
from harness.render.lights import rect_matrix as _rect
from harness.render.variant import sample_chunks
from harness.subjects.base import Subject
from harness.subjects.textures import albedo_map, pattern
from harness.targets.markers import cells, marker_bitmap, marker_frame, quiet_side_mm

TABLE_DEPTH_MM = 10.0
#: Half-size of the table top and backdrop walls beyond twice the camera distance; they are
#: also made large enough to fill the view behind any subject (see Renderer.scene_dict).
BACKDROP_MM = 360.0
#: Texels per cell of a printed target's bitmap, and its ink's and paper's albedo.
TARGET_PX_PER_CELL = 8
TARGET_BLACK, TARGET_WHITE = 0.04, 0.85
#: Shape ids of the rig and the part each is labelled as.
RIG_SHAPES = {"turntable": "turntable", "turntable_side": "turntable", "table": "backdrop", "back": "backdrop",
              "left": "backdrop", "right": "backdrop"}


def placement(capture: CaptureOptions) -> np.ndarray | None:
    """The object-from-turntable transform (4 x 4) of a subject standing ``placement_mm`` off the
    turntable axis and turned ``yaw_deg`` (its pose on the disc at angle 0); None where it stands
    centred and unturned (every transform then stays the identity, to the bit)."""
    if capture.placement_mm == (0.0, 0.0) and capture.yaw_deg == 0.0:
        return None
    turn = rotation_z(capture.yaw_deg)  # turntable_from_object: X_tt = turn X + (x, y, 0)
    out = np.eye(4)
    out[:3, :3] = turn.T
    out[:3, 3] = -turn.T @ np.array([*capture.placement_mm, 0.0])
    return out


def to_object(capture: CaptureOptions, m: np.ndarray) -> np.ndarray:
    """A turntable-frame matrix (4 x 4) in the object frame."""
    p = placement(capture)
    return np.asarray(m, float) if p is None else p @ m


def on_disc(capture: CaptureOptions, centre, *vectors):
    """A point (``centre``) and directions given on the centred disc, where the disc is in the
    object frame (:func:`placement`)."""
    p = placement(capture)
    if p is None:
        return (centre, *vectors)
    return (p[:3, :3] @ centre + p[:3, 3], *(p[:3, :3] @ v for v in vectors))


def camera_pose(subject: Subject, capture: CaptureOptions, angle_deg: float):
    """``(R, t)`` (cam_from_object) of the fixed camera after the table turned ``angle_deg``. The
    camera looks at the turntable axis at the subject's look-at height, wherever the subject
    stands on the disc (:func:`placement`)."""
    e = math.radians(capture.elevation_deg)
    target = subject.look_at_mm()
    eye0 = target + capture.distance_mm * np.array([0.0, -math.cos(e), math.sin(e)])
    eye = rotation_z(-angle_deg) @ eye0
    p = placement(capture)
    if p is not None:
        eye, target = p[:3, :3] @ eye + p[:3, 3], p[:3, :3] @ target + p[:3, 3]
    return look_at(eye, target)


def intrinsics(capture: CaptureOptions) -> Camera:
    w, h = capture.resolution
    return Camera.from_fov(w, h, capture.fov_x_deg, capture.k1, capture.k2, capture.p1, capture.p2)


#: Motion blur: the most an image point moves between two sub-frames of an exposure, pixels.
MOTION_STEP_PX = 0.5
def plastic(bsdf: dict, roughness: float) -> dict:
    """``bsdf`` with every diffuse in it (inside two-sided and normal-map wrappers too) made a
    rough plastic of the same diffuse albedo: a dielectric coat (GGX, ``roughness`` its alpha,
    the index of PLA and acrylic) whose highlights move over the surface as it turns."""
    if bsdf.get("type") == "diffuse":
        out = {"type": "roughplastic", "distribution": "ggx", "alpha": roughness, "int_ior": 1.49}
        if "reflectance" in bsdf:
            out["diffuse_reflectance"] = bsdf["reflectance"]
        return out
    return {k: plastic(v, roughness) if k == "bsdf" and isinstance(v, dict) else v for k, v in bsdf.items()}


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


def _rig_matrix(angle_deg: float, local: np.ndarray, capture: CaptureOptions | None = None) -> list[list[float]]:
    """Object-frame matrix of something fixed on the rig, given in the rig frame (angle 0)."""
    m = np.eye(4)
    m[:3, :3] = rotation_z(-angle_deg)
    m = m @ local
    return (m if capture is None else to_object(capture, m)).tolist()


# --------------------------------------------------------------------------------------------
# Rendering


@dataclass(frozen=True)
class ShapeContext:
    """What a subject's :meth:`~harness.subjects.Subject.shapes` may use."""

    mi: Any  # the Mitsuba module, variant set
    bitmap: Callable[[np.ndarray], dict]  # array -> Mitsuba bitmap texture dict
    folder: Path  # temporary folder for meshes, removed with the renderer
    rng: np.random.Generator  # the scene's texture generator (the turntable's pattern follows)
    px_per_mm: float  # texture resolution for the subject's patterns


class Renderer:
    """Builds the rig with one subject once per (subject, capture) and renders any angle."""

    def __init__(self, subject: Subject, capture: CaptureOptions):
        from harness.render.variant import mitsuba

        self.mi = mitsuba()
        self.subject = subject
        self.capture = capture
        self.part_ids = subject.part_ids()
        self._tmp = tempfile.TemporaryDirectory(prefix="harness-scene-")
        o = subject.options
        rng = np.random.default_rng(o.texture_seed)
        px_per_mm = max(6.0, 4.0 / o.texture_scale_mm, subject.texture_px_per_mm())
        # The subject draws its patterns first, then the turntable's comes from the same generator.
        self._shapes = subject.shapes(ShapeContext(self.mi, self._bitmap, Path(self._tmp.name), rng, px_per_mm))
        if getattr(o, "material", "diffuse") == "plastic":  # the subject's own surfaces, not its targets
            self._shapes = {k: dict(v, bsdf=plastic(v["bsdf"], o.roughness)) if "bsdf" in v else v
                            for k, v in self._shapes.items()}
        self._opacity = subject.opacity()
        self._radius = subject.disc_radius_mm()
        n = min(2048, int(2 * self._radius * px_per_mm))
        p = pattern(o.turntable_texture, (n, n), px_per_mm, o.texture_scale_mm * 1.5, rng)
        self._turntable = albedo_map(p, 0.3, 0.9 if o.turntable_texture != "plain" else 0.0, (0.9, 0.95, 1.0))
        self._disc_path = Path(self._tmp.name) / "disc.obj"
        _disc_obj(self._disc_path, self._radius)
        self._target_parts = self._add_targets()
        self._scenes: dict[tuple, Any] = {}  # posable rigs: (omit, labels) -> the loaded scene

    def _add_targets(self) -> dict[str, str]:
        """The subject's printed targets as rectangles just above the surface each sits on, with
        the dictionary's bitmaps (nearest-neighbour, so cell edges stay sharp); shape id -> part."""
        targets = self.subject.options.targets
        if targets is None:
            return {}
        faces = self.subject.flat_faces()
        n = cells(targets.dictionary)
        parts = {}
        for m in targets.markers:
            centre, u, v, normal = marker_frame(m, faces)
            if m.on == "turntable":  # printed on the disc: where the disc is
                centre, u, v, normal = on_disc(self.capture, centre, u, v, normal)
            half = quiet_side_mm(m, n) / 2
            # Mitsuba's rectangle maps its local +y to the texture's last row: flip the image so
            # its top is along the marker's up.
            img = marker_bitmap(targets.dictionary, m.id, TARGET_PX_PER_CELL)[::-1]
            albedo = np.ascontiguousarray(TARGET_BLACK + (TARGET_WHITE - TARGET_BLACK) * img / 255.0,
                                          dtype=np.float32)
            sid = f"target_{m.id}"
            self._shapes[sid] = {
                "type": "rectangle", "to_world": self.mi.ScalarTransform4f(_rect(centre, u * half, v * half, normal)),
                "bsdf": {"type": "diffuse", "reflectance": dict(self._bitmap(albedo), filter_type="nearest")}}
            # On the disc they turn with it; at a pose they belong to no measured part.
            parts[sid] = {"turntable": "turntable", "pose": "backdrop"}.get(m.on, m.on)
        return parts

    def close(self) -> None:
        self._scenes.clear()
        self._tmp.cleanup()

    def _bitmap(self, data: np.ndarray) -> dict:
        return {"type": "bitmap", "bitmap": self.mi.Bitmap(data), "raw": data.ndim == 2,
                "filter_type": "bilinear", "wrap_mode": "clamp"}

    def render(self, angle_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Linear RGB radiance ``(H, W, 3) float32``, object-frame position ``(H, W, 3)`` and
        part labels ``(H, W) uint8`` (values from the subject's part_ids()) of one angle.

        Pixels that see nothing have position (0, 0, 0); positions come from a pinhole with one
        sample at each pixel centre, so they are exact, never blends.
        """
        return self.subject.render(View(self, angle_deg))

    def _posed(self, angle_deg: float) -> dict[str, np.ndarray]:
        """Everything in the scene that moves when the table turns ``angle_deg``, by its Mitsuba
        parameter name: the camera (both sensors), the table top and backdrop walls, the lamp
        and the soft boxes (the subject and the disc stay put: the rig turns by -angle)."""
        c = self.capture
        R, t = camera_pose(self.subject, c, angle_deg)
        world_from_cam = np.eye(4)
        world_from_cam[:3, :3] = R.T @ np.diag([-1.0, -1.0, 1.0])  # Mitsuba: x left, y up
        world_from_cam[:3, 3] = -R.T @ t
        wall = 2.5 * self._radius
        # The table top and walls fill the view behind the subject with margin at any field of view.
        big = max(BACKDROP_MM + 2.0 * c.distance_mm,
                  2.0 * math.tan(math.radians(c.fov_x_deg) / 2) * (c.distance_mm + 2 * wall))
        X, Y, Z = np.eye(3)
        out = {"sensor.to_world": world_from_cam, "aov_sensor.to_world": world_from_cam,
               "table.to_world": _rect([0, 0, -TABLE_DEPTH_MM], X * big, Y * big, Z),
               "back.to_world": _rect([0, wall, big / 2 - TABLE_DEPTH_MM], X * big, Z * big / 2, -Y),
               "left.to_world": _rect([-wall, 0, big / 2 - TABLE_DEPTH_MM], Y * big, Z * big / 2, X),
               "right.to_world": _rect([wall, 0, big / 2 - TABLE_DEPTH_MM], -Y * big, Z * big / 2, -X)}
        for name in ("table", "back", "left", "right"):
            out[f"{name}.to_world"] = np.array(_rig_matrix(angle_deg, out[f"{name}.to_world"], c))
        if c.lamp > 0:
            out["lamp.position"] = -R.T @ t + np.array([0.0, 0.0, 0.08 * c.distance_mm])
        if c.softboxes > 0:
            for name, box in softboxes(self.subject.look_at_mm(), wall, c.softboxes, c.softbox_balance).items():
                out[f"{name}.to_world"] = np.array(_rig_matrix(angle_deg, box["matrix"], c))
        return out

    @property
    def posable(self) -> bool:
        """Whether this rig's scenes are loaded once and posed for each angle (see :meth:`scene`):
        a rig with area lights, whose printed textures made a scene load and its first render
        cost 0.7-1 s a view (issue 31). A lamp-only rig (the clean one) loads each view's scene
        as it always did, so its renders keep their bits and keys."""
        return self.capture.softboxes > 0

    def scene(self, angle_deg: float, omit: tuple[str, ...] = (), labels: bool = False):
        """The loaded scene of ``angle_deg`` without the subject's shapes ``omit`` names (or its
        part-coded copy, ``labels``). On a posable rig each kind is loaded once, at angle 0
        without merging the rig's shapes (so each keeps its own transform), and re-posed for
        every angle by setting :meth:`_posed`'s parameters: a scene's state then depends on the
        angle alone, never on the angles rendered before, and processes that split a capture's
        views render each as one process would (tested)."""
        mi = self.mi
        if not self.posable:
            d = self.scene_dict(angle_deg, omit)
            return mi.load_dict(self._label_scene(d) if labels else d)
        key = (tuple(omit), labels)
        if key not in self._scenes:
            d = self.scene_dict(0.0, omit)
            self._scenes[key] = mi.load_dict(self._label_scene(d) if labels else d, optimize=False)
        scene = self._scenes[key]
        self.pose(scene, angle_deg)
        return scene

    def pose(self, scene, angle_deg: float) -> None:
        """Set every angle-dependent parameter of a scene from :meth:`scene` to ``angle_deg``."""
        mi = self.mi
        params = mi.traverse(scene)
        for key, value in self._posed(angle_deg).items():
            params[key] = mi.Transform4f(value.astype(np.float32)) if value.shape == (4, 4) else mi.Point3f(*map(float, value))
        params.update()

    def lights(self) -> tuple[str, ...]:
        """The rig's lights: the lamp where it is on, the two soft boxes where they are."""
        c = self.capture
        return (("lamp",) if c.lamp > 0 else ()) + (("softbox_left", "softbox_right") if c.softboxes > 0 else ())

    def scene_dict(self, angle_deg: float, omit: tuple[str, ...] = (), lights: tuple[str, ...] | None = None) -> dict:
        """The Mitsuba scene dict of one angle: the rig with its ``lights`` (all by default),
        then the subject's shapes but those whose ids start with one of ``omit``."""
        c = self.capture
        w, h = c.resolution
        posed = self._posed(angle_deg)
        T = self.mi.ScalarTransform4f
        to_world = T(posed["sensor.to_world"].tolist())
        film = {"type": "hdrfilm", "width": w, "height": h, "pixel_format": "rgb",
                # Box: each sample lands in one pixel only (see radiance on determinism).
                "rfilter": {"type": "box"}}
        if c.aperture_radius_mm > 0:
            focus = c.focus_mm if c.focus_mm is not None else c.distance_mm
            sensor = {"type": "thinlens", "aperture_radius": c.aperture_radius_mm,
                      "focus_distance": focus}
        else:
            sensor = {"type": "perspective"}
        sensor.update({"fov": c.fov_x_deg, "fov_axis": "x", "to_world": to_world,
                       "near_clip": 1.0, "far_clip": 1e5, "film": film,
                       # A different sampler seed per view: with one seed, the Monte Carlo noise on the
                       # static backdrop repeats exactly and matches as a stationary watermark. (The
                       # seed radiance passes to each render call differs per view too; a posed
                       # scene keeps angle 0's here and relies on that.)
                       "sampler": {"type": "independent", "sample_count": c.spp,
                                   "seed": int(round(angle_deg * 1000)) % 2**31}})
        aov_sensor = {"type": "perspective", "fov": c.fov_x_deg, "fov_axis": "x",
                      "to_world": to_world, "near_clip": 1.0, "far_clip": 1e5,
                      "film": {"type": "hdrfilm", "width": w, "height": h,
                               "rfilter": {"type": "box"}},
                      "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}}

        white = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.85, 0.85, 0.85]}}
        d = {
            "type": "scene",
            "integrator": {"type": "direct"},
            "sensor": sensor,
            "aov_sensor": aov_sensor,
            "turntable": {"type": "obj", "filename": str(self._disc_path),
                          "bsdf": {"type": "diffuse", "reflectance": self._bitmap(self._turntable)}},
            "turntable_side": {"type": "cylinder", "p0": [0, 0, -TABLE_DEPTH_MM], "p1": [0, 0, 0],
                               "radius": self._radius,
                               "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.2, 0.2, 0.2]}}},
        }
        disc = placement(c)  # the disc turns with the subject; off centre, it sits off the object's axis
        if disc is not None:
            d["turntable"]["to_world"] = T(disc.tolist())
            axis = disc[:3, 3].tolist()  # the rim is round: only where its axis is matters
            d["turntable_side"].update(p0=[axis[0], axis[1], -TABLE_DEPTH_MM], p1=[axis[0], axis[1], 0.0])
        # Fixed on the rig: a white table top, the backdrop behind and on both sides.
        for wall in ("table", "back", "left", "right"):
            d[wall] = {"type": "rectangle", "bsdf": white, "to_world": T(posed[f"{wall}.to_world"].tolist())}
        lights = self.lights() if lights is None else lights
        if "lamp" in lights:
            # One point lamp just above the lens, as a ring light on a macro rig. A single lamp
            # is sampled exactly, so its render carries no Monte Carlo noise (with several
            # lights Mitsuba picks one per sample, and partial shadowing turns into grain that
            # would swamp the sensor model: see radiance); and every face the camera sees is lit.
            d["lamp"] = {"type": "point", "position": posed["lamp.position"].tolist(),
                         "intensity": {"type": "rgb", "value": [c.lamp * LAMP_IRRADIANCE * c.distance_mm ** 2] * 3}}
        boxes = [k for k in lights if k.startswith("softbox")]
        if boxes:
            for name, box in softboxes(self.subject.look_at_mm(), 2.5 * self._radius, c.softboxes, c.softbox_balance).items():
                if name in boxes:
                    d[name] = {"type": "rectangle", "to_world": T(posed[f"{name}.to_world"].tolist()),
                               "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [box["radiance"]] * 3}}}
            # Every light in one render, each with its own samples (harness.render.lights): the
            # lamp once, exactly; each soft box light_samples times a camera sample, stratified
            # over the box and across the pixel's samples (multi-jittered), without BSDF samples.
            # The grain this leaves on the backdrop is measured by benchmarks/rig.py against the
            # sensor's noise (the paper rig's file says what it chose and why).
            from harness.render.lights import integrator, register

            register(self.mi)
            d["integrator"] = integrator(c.light_samples)
            d["sensor"]["sampler"] = dict(d["sensor"]["sampler"], type="multijitter")
        d.update({k: v for k, v in self._shapes.items() if not any(k.startswith(o) for o in omit)})
        return d

    def radiance(self, scene, angle_deg: float, omit: tuple[str, ...] = ()) -> np.ndarray:
        """The camera's radiance at ``spp`` samples per pixel, reproducible to the bit.

        A multi-sample render accumulates each pixel's samples with atomic adds, in an order that
        varies from run to run wherever one pixel's samples are split between threads; after
        quantisation a few pixels then differ, and so do SIFT keypoints and the final numbers.
        Dr.Jit's LLVM back end hands threads blocks of a power-of-two number of samples, and a
        pixel's samples are consecutive, so a render with a power-of-two sample count never
        splits a pixel and is reproducible in one call. So ``spp`` is rendered as its binary
        digits (16 as one call, 12 as 8 + 4), each chunk from its own seed, combined in a fixed
        order; elsewhere (CUDA, an unknown block size) as one-sample passes (box filter: no two
        samples of a pass meet in a pixel).

        Every light is in the one scene (the soft boxes through :mod:`harness.render.lights`,
        which gives each light its own samples). With motion blur the exposure is split into
        sub-frames at the angles the table passes (:meth:`exposure_frames`), the samples shared
        between them, each sub-frame's scene loaded once. ``scene`` is the loaded scene of
        ``angle_deg`` without the shapes ``omit`` names.
        """
        mi = self.mi
        base = int(round(angle_deg * 1000)) % 2**20 * 1024
        total, calls = None, 0
        frames = self.exposure_frames(angle_deg)
        for frame_angle, samples in frames:
            if frame_angle == angle_deg:
                loaded = scene
            elif self.posable:
                loaded = scene
                self.pose(scene, frame_angle)
            else:
                loaded = mi.load_dict(self.scene_dict(frame_angle, omit))
            for n in sample_chunks(samples, mi.variant()):
                img = np.array(mi.render(loaded, sensor=loaded.sensors()[0], spp=n, seed=base + calls),
                               dtype=np.float64)[..., :3] * n
                total = img if total is None else total + img
                calls += 1
        if self.posable and len(frames) > 1:
            self.pose(scene, angle_deg)  # back at the nominal angle, where the ground truth is
        return (total / self.capture.spp).astype(np.float32)

    def exposure_frames(self, angle_deg: float) -> list[tuple[float, int]]:
        """``(angle, samples)`` of each sub-frame of the exposure: the nominal angle with every
        sample when the table stands still; with motion blur, sub-frames spread evenly over the
        angle turned while the shutter is open (centred on the nominal angle, where the ground
        truth is), as many as keep the subject's outer edge within ``MOTION_STEP_PX`` between
        two of them, up to one per sample (a longer blur needs more samples to stay smooth)."""
        c = self.capture
        blur = c.motion_blur_deg
        if blur <= 0:
            return [(angle_deg, c.spp)]
        reach = self._radius  # the disc's rim is the fastest point that turns
        px = intrinsics(c).f * reach * math.radians(blur) / max(c.distance_mm - reach, 1e-6)
        k = int(min(c.spp, max(1, math.ceil(px / MOTION_STEP_PX))))
        return [(angle_deg + blur * ((j + 0.5) / k - 0.5), c.spp // k + (j < c.spp % k)) for j in range(k)]

    def labelled(self, angle_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, part labels and opacity at every pixel centre of one angle, exactly.

        The same geometry with every shape's BSDF a plain diffuse whose albedo codes its part id
        (red) and, on the subject's semi-transparent shapes, their opacity (green), read back by
        the albedo AOV: the labels are the shape hit at each pixel centre, and a membrane counts
        wherever it is.
        """
        mi = self.mi
        coded = self.scene(angle_deg, labels=True)
        aov = mi.load_dict({"type": "aov", "aovs": "pos:position,alb:albedo"})
        out = np.array(mi.render(coded, sensor=coded.sensors()[1], integrator=aov), dtype=np.float32)
        pos = out[..., :3]
        labels = np.rint(out[..., 3] * 255.0).astype(np.uint8)
        labels[~np.any(pos != 0, axis=-1)] = self.part_ids["none"]
        return pos, labels, np.clip(out[..., 4], 0.0, 1.0)

    def positions(self, scene) -> np.ndarray:
        """Object-frame position at every pixel centre of a loaded scene (0 where nothing is hit)."""
        mi = self.mi
        aov = mi.load_dict({"type": "aov", "aovs": "pos:position"})
        return np.array(mi.render(scene, sensor=scene.sensors()[1], integrator=aov), dtype=np.float32)[..., -3:]

    def _shape_part(self, shape_id: str) -> int:
        part = RIG_SHAPES.get(shape_id) or self._target_parts.get(shape_id) or self.subject.part_of_shape(shape_id)
        if part is None:
            raise ValueError(f"shape {shape_id!r} of subject {self.subject.name!r} is not prefixed by one of "
                             f"its parts ({', '.join(self.subject.parts)})")
        return self.part_ids[part]

    def _label_scene(self, d: dict) -> dict:
        out = {}
        for key, value in d.items():
            if isinstance(value, dict) and "bsdf" in value:
                pid = self._shape_part(key) / 255.0
                if key in self._opacity:
                    alpha = self._opacity[key]
                    code = np.stack([np.full_like(alpha, pid), alpha, np.zeros_like(alpha)], axis=-1)
                    reflectance = dict(self._bitmap(code), raw=True, filter_type="nearest")
                else:
                    reflectance = {"type": "rgb", "value": [pid, 0.0, 0.0]}
                value = dict(value, bsdf={"type": "diffuse", "reflectance": reflectance})
            out[key] = value
        return out


class View:
    """The rig with its subject at one turntable angle: what a subject's render() works with."""

    def __init__(self, renderer: Renderer, angle_deg: float):
        self.renderer = renderer
        self.angle_deg = angle_deg
        self._omitted: dict[int, tuple] = {}

    @property
    def part_ids(self) -> dict[str, int]:
        return self.renderer.part_ids

    def load(self, omit: tuple[str, ...] = ()):
        """The loaded Mitsuba scene, without the subject's shapes whose ids start with ``omit``."""
        scene = self.renderer.scene(self.angle_deg, tuple(omit))
        self._omitted[id(scene)] = (scene, tuple(omit))  # the scene is held, so its id stays its own
        return scene

    def radiance(self, scene) -> np.ndarray:
        """Linear RGB radiance of a scene from :meth:`load`, reproducible to the bit (with the
        rig's lights and motion blur, see :meth:`Renderer.radiance`)."""
        omit = self._omitted.get(id(scene), (None, ()))[1]
        return self.renderer.radiance(scene, self.angle_deg, omit)

    def positions(self, scene) -> np.ndarray:
        return self.renderer.positions(scene)

    def labelled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, labels and opacity from the shape hit at each pixel centre."""
        return self.renderer.labelled(self.angle_deg)
