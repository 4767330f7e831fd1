"""Option dataclasses: the single source of every option's default, type and range.

Each option is a dataclass field whose metadata holds a :class:`Spec` (how a sweep file's value
is checked). :mod:`harness.sweep.parser` parses sweep files into these; a subject's own options
(:mod:`harness.subjects`) are declared the same way. Nothing here parses files or imports the
pipeline, so every module can import it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable

#: Seeds are 32-bit for COLMAP's random generator.
MAX_SEED = 2**31 - 1
#: Surface patterns a subject or the turntable can carry (see harness.subjects.textures).
TEXTURES = ("speckle", "noise", "plain", "printed")

def _num(x: float) -> str:
    """A bound as a person writes it: 2147483647 and 1000000, not 2.14748e+09 and 1e+06."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


# --------------------------------------------------------------------------------------------
# Field specifications: the dataclasses are the single source of defaults, types and ranges.


@dataclass(frozen=True)
class Spec:
    """How one option is checked. ``n`` is the length of a vector option (None for scalars)."""

    kind: type
    n: int | None = None
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple | None = None
    sweep: bool = True
    optional: bool = False
    check: Callable[[Any], str | None] | None = None

    def accepted(self) -> str:
        if self.choices is not None:
            what = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            what = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}[
                self.kind
            ]
            if self.lo is not None or self.hi is not None:
                lo = "" if self.lo is None else ("(" if self.lo_open else "[") + _num(self.lo)
                hi = "" if self.hi is None else _num(self.hi) + (")" if self.hi_open else "]")
                if self.lo is None:
                    what += f" {'<' if self.hi_open else '<='} {_num(self.hi)}"
                elif self.hi is None:
                    what += f" {'>' if self.lo_open else '>='} {_num(self.lo)}"
                else:
                    what += f" in {lo}, {hi}"
        if self.n is not None:
            what = f"a list of {self.n} values, each {what}"
        if self.optional:
            what += ", or null"
        return what

    def coerce(self, value: Any) -> tuple[Any, str | None]:
        """Return ``(value, None)`` converted to the option's type, or ``(None, why)``."""
        if value is None and self.optional:
            return None, None
        if self.n is not None:
            if not isinstance(value, (list, tuple)) or len(value) != self.n:
                return None, f"expected {self.accepted()}"
            items = []
            for v in value:
                c, why = self._coerce_scalar(v)
                if why:
                    return None, why
                items.append(c)
            return tuple(items), None
        return self._coerce_scalar(value)

    def _coerce_scalar(self, v: Any) -> tuple[Any, str | None]:
        bad = None, f"expected {self.accepted()}"
        if self.kind is bool:
            return (v, None) if isinstance(v, bool) else bad
        if self.kind in (int, float):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return bad
            if self.kind is int:
                if isinstance(v, float) and not v.is_integer():
                    return bad
                v = int(v)
            else:
                v = float(v)
                if not math.isfinite(v):
                    return bad
            if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
                return bad
            if self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)):
                return bad
        elif self.kind is str:
            if not isinstance(v, str):
                return bad
        if self.choices is not None and v not in self.choices:
            return bad
        if self.check is not None:
            why = self.check(v)
            if why:
                return None, why
        return v, None


def opt(default: Any, spec: Spec, omit_default: bool = False) -> Any:
    """An option field. ``omit_default``: leave it out of hashes while it has its default (for
    options added later, so existing caches and results keep their keys); such a field is also
    left out of the dataclass's repr, which older keys hashed (see :func:`hash_form`)."""
    return field(default=default, repr=not omit_default, metadata={"spec": spec, "omit_default": omit_default})


def hash_form(obj: Any) -> Any:
    """An options dataclass as a cache key holds it inside a dict: the dataclass itself (hashed
    by its repr, as keys were made before its ``omit_default`` fields existed) while those are
    at their defaults, else its JSON form, which names them, so a changed value changes the key."""
    at_defaults = all(getattr(obj, f.name) == f.default for f in dataclasses.fields(obj)
                      if f.metadata.get("omit_default"))
    return obj if at_defaults else to_jsonable(obj)


def odd_positive(v: int) -> str | None:
    return None if v >= 1 and v % 2 == 1 else "expected an odd integer >= 1"


def signed_odd(v: int) -> str | None:
    return None if v % 2 == 1 or v % 2 == -1 else "expected an odd integer (negative: low pass, positive: high pass)"


@dataclass(frozen=True, kw_only=True)
class CaptureOptions:
    """The fixed camera and sensor. Views cover one revolution: ``floor(360 / angle_step)``."""

    #: Turntable rotation between consecutive views, in degrees.
    angle_step: float = opt(9.0, Spec(float, lo=0.0, hi=180.0, lo_open=True))
    #: Image width and height in pixels (the paper's sensor is 2048 x 1536).
    resolution: tuple[int, int] = opt((2048, 1536), Spec(int, n=2, lo=16, hi=16384))
    #: Horizontal field of view of the lens, degrees.
    fov_deg: float = opt(30.0, Spec(float, lo=1.0, hi=120.0))
    #: Distance from the camera to the turntable axis at the subject's mid-height.
    distance_mm: float = opt(230.0, Spec(float, lo=1.0, lo_open=True, hi=100000.0))
    #: Camera elevation above the turntable plane, degrees.
    elevation_deg: float = opt(25.0, Spec(float, lo=-80.0, hi=80.0))
    #: Monte Carlo samples per pixel of the Mitsuba render.
    spp: int = opt(16, Spec(int, lo=1, hi=4096))
    #: Read noise: standard deviation as a fraction of full scale.
    noise: float = opt(0.01, Spec(float, lo=0.0, hi=0.5))
    #: Electrons at full scale, which sets the shot noise; 0 disables shot noise.
    full_well: float = opt(20000.0, Spec(float, lo=0.0, hi=1e7))
    #: Exposure multiplier applied to scene radiance before the sensor clips at 1.
    exposure: float = opt(1.0, Spec(float, lo=0.0, lo_open=True, hi=100.0))
    #: Thin-lens aperture radius; 0 is a pinhole (everything in focus).
    aperture_mm: float = opt(0.0, Spec(float, lo=0.0, hi=100.0))
    #: Focus distance; null focuses on the turntable axis.
    focus_mm: float | None = opt(None, Spec(float, lo=1.0, hi=100000.0, optional=True))
    #: Radial distortion of the lens, COLMAP's SIMPLE_RADIAL k1 (normalised coordinates).
    k1: float = opt(0.0, Spec(float, lo=-0.5, hi=0.5))
    # Camera effects of the sensor model (harness.render.sensor.sensor). Each is off at its default
    # and then left out of every hash, so captures made before they existed keep their keys.
    #: Natural vignetting: irradiance falls as cos^4 of the angle off the optical axis.
    cos4_falloff: bool = opt(False, Spec(bool), omit_default=True)
    #: Lens vignetting on top: gain 1 - v (r / r_corner)^2, 0 (none) to 1 (black corners).
    vignetting: float = opt(0.0, Spec(float, lo=0.0, hi=1.0), omit_default=True)
    #: Lateral chromatic aberration: red magnified by 1 + c and blue by 1 - c about the principal
    #: point (green is the geometry the ground truth describes).
    chromatic_aberration: float = opt(0.0, Spec(float, lo=-0.01, hi=0.01), omit_default=True)
    #: A Bayer colour filter (RGGB) on the sensor and OpenCV's demosaicing, as in every colour camera.
    bayer: bool = opt(False, Spec(bool), omit_default=True)
    #: JPEG compression at this quality (1-100; USB cameras stream MJPEG); 0 is none.
    jpeg_quality: int = opt(0, Spec(int, lo=0, hi=100), omit_default=True)
    #: Auto-exposure drift: each view's exposure times a factor drawn in [1 - d, 1 + d] (seeded
    #: by the seed and the view's angle).
    exposure_drift: float = opt(0.0, Spec(float, lo=0.0, hi=0.5), omit_default=True)
    #: White-balance drift: each view's red and blue gains drawn in [1 - d, 1 + d] (seeded).
    white_balance_drift: float = opt(0.0, Spec(float, lo=0.0, hi=0.5), omit_default=True)
    # The lens as optics (issue 13): with ``focal_length_mm`` the field of view follows from it
    # and the sensor's width, and with ``f_number`` the aperture (so depth of field follows from
    # the optics). Each replaces its counterpart above; a sweep may not set both of a pair.
    #: Focal length of the lens, mm; null keeps ``fov_deg``.
    focal_length_mm: float | None = opt(None, Spec(float, lo=1.0, hi=2000.0, optional=True), omit_default=True)
    #: Width of the sensor's active area, mm (a 1/2-inch 3-megapixel sensor: 6.4 mm).
    sensor_width_mm: float = opt(6.4, Spec(float, lo=1.0, hi=100.0), omit_default=True)
    #: f-number of the lens: the entrance pupil is focal length / f-number across; null keeps
    #: ``aperture_mm``. Needs ``focal_length_mm``.
    f_number: float | None = opt(None, Spec(float, lo=0.5, hi=128.0, optional=True), omit_default=True)
    #: Radial distortion beyond k1, and tangential (decentring) distortion: OpenCV's k2, p1, p2,
    #: which COLMAP's ``OPENCV`` camera model can represent and ``SIMPLE_RADIAL`` cannot.
    k2: float = opt(0.0, Spec(float, lo=-0.5, hi=0.5), omit_default=True)
    #: Tangential distortion along x (OpenCV's p1).
    p1: float = opt(0.0, Spec(float, lo=-0.05, hi=0.05), omit_default=True)
    #: Tangential distortion along y (OpenCV's p2).
    p2: float = opt(0.0, Spec(float, lo=-0.05, hi=0.05), omit_default=True)
    #: Exposure time, seconds; with ``turntable_dps`` it blurs each view by the angle the table
    #: turns while the shutter is open (continuous-rotation capture).
    shutter_s: float = opt(0.0, Spec(float, lo=0.0, hi=10.0), omit_default=True)
    #: Speed of the turntable during the exposure, degrees per second; 0 stops it for each view.
    turntable_dps: float = opt(0.0, Spec(float, lo=0.0, hi=360.0), omit_default=True)
    #: Two soft boxes fixed on the rig, left and right of the camera, as product rigs use (their
    #: shading and cast shadows move over the subject as it turns): radiance, relative to the
    #: level that lights a white face head-on as the lamp at the lens does; 0 is none.
    softboxes: float = opt(0.0, Spec(float, lo=0.0, hi=10.0), omit_default=True)
    #: The lamp just above the lens, relative to its default power; 0 turns it off.
    lamp: float = opt(1.0, Spec(float, lo=0.0, hi=10.0), omit_default=True)
    #: Samples of the soft boxes per pixel sample (their penumbras and highlights are
    #: integrated by emitter sampling; more samples, less grain).
    light_samples: int = opt(4, Spec(int, lo=1, hi=64), omit_default=True)
    #: The soft boxes' imbalance: the left one at (1 + this), the right at (1 - this) of their level.
    softbox_balance: float = opt(0.0, Spec(float, lo=-0.5, hi=0.5), omit_default=True)
    #: Where the subject stands on the turntable: its origin's offset from the turntable axis
    #: (x, y in mm at the first view), and its turn about its own vertical axis (degrees). The
    #: camera keeps looking at the turntable axis, as on a real rig. A sweep's ``trials:`` draws
    #: them per seed (harness.sweep.trials).
    placement_mm: tuple[float, float] = opt((0.0, 0.0), Spec(float, n=2, lo=-20.0, hi=20.0), omit_default=True)
    #: The subject's turn on the turntable about its own vertical axis, degrees.
    yaw_deg: float = opt(0.0, Spec(float, lo=-180.0, hi=180.0), omit_default=True)
    #: The turntable's angle at the first view (degrees); view i is at start + i x angle_step.
    start_angle_deg: float = opt(0.0, Spec(float, lo=0.0, hi=360.0, hi_open=True), omit_default=True)
    #: The seed of the sensor's noise and drifts; -1: the cell's seed.
    sensor_seed: int = opt(-1, Spec(int, lo=-1, hi=2**31 - 1), omit_default=True)

    @property
    def fov_x_deg(self) -> float:
        """Horizontal field of view: from the focal length and sensor width where given."""
        if self.focal_length_mm is None:
            return self.fov_deg
        return math.degrees(2.0 * math.atan(self.sensor_width_mm / (2.0 * self.focal_length_mm)))

    @property
    def aperture_radius_mm(self) -> float:
        """Radius of the thin lens's aperture: half the entrance pupil, f / (2 N), where an
        f-number is given; else ``aperture_mm``. 0 is a pinhole."""
        if self.f_number is not None and self.focal_length_mm is not None:
            return self.focal_length_mm / (2.0 * self.f_number)
        return self.aperture_mm

    @property
    def motion_blur_deg(self) -> float:
        """The angle the turntable turns while the shutter is open."""
        return self.shutter_s * self.turntable_dps

    @property
    def n_views(self) -> int:
        # The tolerance keeps 360 / 7.2 = 50 views exact despite binary floating point.
        return int(math.floor(360.0 / self.angle_step + 1e-9))


_PYCOLMAP_SECTIONS = {
    # sweep-file section -> name of the pycolmap options class its keys are checked against
    "sift": "SiftExtractionOptions",
    "matching": "SiftMatchingOptions",
    "verification": "TwoViewGeometryOptions",
    "mapper": "IncrementalPipelineOptions",
}


@dataclass(frozen=True, kw_only=True)
class ReconstructionOptions:
    """Structure-from-motion with pycolmap. The four dict sections pass straight to pycolmap."""

    #: ``sequential``: each view with its ``overlap`` successors around the ring, including
    #: the wrap-around from the last view to the first; ``exhaustive``: every pair.
    matcher: str = opt("sequential", Spec(str, choices=("sequential", "exhaustive")))
    #: Successors each view is matched with by the ``sequential`` matcher.
    overlap: int = opt(3, Spec(int, lo=1, hi=1000))
    #: COLMAP's camera model for the images (all views share one camera).
    camera_model: str = opt(
        "SIMPLE_RADIAL",
        Spec(str, choices=("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV")),
    )
    #: The most SIFT features extracted from an image, as COLMAP counts it: a soft limit that
    #: keeps whole scale levels, before a keypoint with two dominant orientations is stored
    #: twice, so an image can hold more (the paper rig's dragonfly under CLAHE 4: about 14,700
    #: features at 11,600 distinct positions for 8192).
    max_num_features: int = opt(8192, Spec(int, lo=16, hi=1_000_000))
    #: Threads per cell for extraction, matching and mapping. 1 makes RANSAC deterministic.
    num_threads: int = opt(1, Spec(int, lo=1, hi=256))
    #: Where SIFT extraction and matching run: ``auto`` takes a CUDA device when pycolmap was
    #: built with CUDA (``pycolmap-cuda12``) and one answers, else the CPU; ``cuda`` is refused
    #: on a machine without. GPU SIFT finds other features than CPU SIFT, so the device is part
    #: of the feature and match cache keys and recorded per cell (``extract_device``).
    device: str = opt("auto", Spec(str, choices=("auto", "cpu", "cuda")), omit_default=True)
    #: The camera's intrinsics: ``estimate`` (from EXIF or COLMAP's prior, refined in bundle
    #: adjustment) or ``known``: each photograph's calibrated camera from the scene's truth model,
    #: scaled with any resize, held fixed in bundle adjustment (photographs with a truth only).
    intrinsics: str = opt("estimate", Spec(str, choices=("estimate", "known")), omit_default=True)
    #: Refine the principal point in bundle adjustment (``estimate`` only). COLMAP's default is
    #: no: with few, similar views it is poorly constrained and drifts.
    refine_principal_point: bool = opt(False, Spec(bool), omit_default=True)
    #: pycolmap's SiftExtractionOptions by name (e.g. ``peak_threshold``), checked against its bounds.
    sift: tuple = ()
    #: pycolmap's SiftMatchingOptions by name (e.g. ``max_ratio``).
    matching: tuple = ()
    #: pycolmap's TwoViewGeometryOptions by name (e.g. ``min_num_inliers``): the geometric verification.
    verification: tuple = ()
    #: pycolmap's IncrementalPipelineOptions by name (e.g. ``min_model_size``).
    mapper: tuple = ()


@dataclass(frozen=True, kw_only=True)
class MeasurementOptions:
    """How lengths are measured on the reconstruction."""

    #: The length the model is scaled to (SfM has no scale); it gets no error of its own. Null
    #: takes the subject's own (the cuboid's y1, the dragonfly markers' outer distance); the
    #: accepted names are the subject's lengths that may be a reference.
    reference: str | None = opt(None, Spec(str, optional=True))
    #: Scale bars: a target corner's views must reproject its triangulated point within this
    #: many pixels (of the model's images) to count.
    target_gate_px: float = opt(2.0, Spec(float, lo=0.05, hi=100.0), omit_default=True)
    #: Photographs with a truth model: how the model's camera centres are aligned to the true
    #: ones before pose errors and baselines are read: ``least_squares`` over every registered
    #: camera, or ``robust`` (least trimmed squares, then the cameras within 3 robust sd).
    alignment: str = opt("least_squares", Spec(str, choices=("least_squares", "robust")), omit_default=True)


@dataclass(frozen=True, kw_only=True)
class DenseOptions:
    """The dense stage (harness.pipeline.dense): depth maps of every registered view, fused into a point
    cloud that every subject is measured on beside its sparse points."""

    #: Run the dense stage and measure on its cloud too (``dense_*`` columns).
    enabled: bool = opt(False, Spec(bool))
    #: ``auto``: COLMAP's PatchMatch where pycolmap has CUDA and a device, else ``sgbm``
    #: (OpenCV's semi-global matching on the CPU).
    backend: str = opt("auto", Spec(str, choices=("auto", "sgbm", "patchmatch")))
    #: Each view's stereo partner: the registered view whose optical axis is nearest this angle.
    pair_angle_deg: float = opt(10.0, Spec(float, lo=1.0, hi=60.0))
    #: Matching block of the semi-global matcher, pixels (odd).
    block_size: int = opt(5, Spec(int, lo=1, hi=21, check=odd_positive))
    #: SGBM's uniqueness margin, percent: the best cost must beat the second best by this much.
    uniqueness: int = opt(10, Spec(int, lo=0, hi=100))
    #: SGBM's speckle filter: connected disparity blobs smaller than this many pixels are dropped.
    speckle_window: int = opt(100, Spec(int, lo=0, hi=10000))
    #: A pixel is matched only where its neighbourhood (2 x block_size + 1 square) varies by
    #: more than this many times the image's noise (standard deviation); 0 matches everywhere.
    #: Plain surfaces carry no signal to match: without it, SGBM fills them in by smoothness.
    min_texture: float = opt(2.0, Spec(float, lo=0.0, hi=100.0))
    #: Pixels this close to a depth discontinuity (a disparity step over 3 px) or to an
    #: unmatched pixel are dropped: SGBM's blocks spread the nearer surface's depth across a
    #: silhouette. 0 keeps them.
    edge_margin: int = opt(3, Spec(int, lo=0, hi=50))
    #: A pixel's point is kept when this many depth maps (its own included) agree on it.
    min_views: int = opt(3, Spec(int, lo=1, hi=20))
    #: Views each way around the ring whose depth maps are checked against a view's.
    window: int = opt(2, Spec(int, lo=1, hi=10))
    #: Agreement: depths within this fraction of each other.
    depth_tolerance: float = opt(0.01, Spec(float, lo=1e-4, hi=0.5))
    #: Every stride-th pixel of each view (each way) becomes a point.
    stride: int = opt(2, Spec(int, lo=1, hi=32))


@dataclass(frozen=True)
class PreprocessStep:
    """One image operation of the chain, by registered name, with its parameters."""

    op: str
    params: tuple[tuple[str, Any], ...]

    def kwargs(self) -> dict[str, Any]:
        return dict(self.params)


@dataclass(frozen=True, kw_only=True)
class CellConfig:
    """Everything that determines one grid cell's result, seed included."""

    name: str
    scene: Any  # the subject's options (a harness.subjects.SubjectOptions)
    capture: CaptureOptions
    preprocess: tuple[PreprocessStep, ...]
    reconstruction: ReconstructionOptions
    measurement: MeasurementOptions
    seed: int
    #: Left out of the hash while off, so results made before the dense stage keep their keys.
    dense: DenseOptions = field(default=DenseOptions(), metadata={"omit_default": True})
    #: The rig preset the sweep named (``rigs/<name>.yaml``; its options are in ``capture`` and
    #: ``scene``); left out of the hash as ``clean``, today's rig, so older results keep their keys.
    rig: str = field(default="clean", metadata={"omit_default": True})
    #: The factors the seed drew into the options (a sweep's ``trials: vary``, harness.sweep.trials);
    #: left out of the hash as (), the sensor alone, so older results keep their keys.
    trials: tuple[str, ...] = field(default=(), metadata={"omit_default": True})

    def to_dict(self) -> dict:
        return to_jsonable(self)


# --------------------------------------------------------------------------------------------
# Hashing


#: The sweep file's option sections and the dataclass each is read into (the parser, the JSON
#: Schema and the option reference all take them from here).
SECTIONS = {"capture": CaptureOptions, "reconstruction": ReconstructionOptions, "measurement": MeasurementOptions,
            "dense": DenseOptions}


def to_jsonable(obj: Any) -> Any:
    if hasattr(type(obj), "__json__"):  # a value with a file form of its own (harness.targets.spec.Targets)
        return to_jsonable(obj.__json__())
    if dataclasses.is_dataclass(obj):
        # A field marked ``omit_default`` (one added after results were hashed) is left out at
        # its default, so the hashes of everything that does not use it stay as they were.
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if not (f.metadata.get("omit_default") and getattr(obj, f.name) == f.default)}
    if isinstance(obj, PreprocessStep):
        return {"op": obj.op, **{k: to_jsonable(v) for k, v in obj.params}}
    if isinstance(obj, tuple) and obj and all(
        isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str) for p in obj
    ):
        return {k: to_jsonable(v) for k, v in obj}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    return obj


def stable_hash(obj: Any, length: int = 12) -> str:
    """Hash of a JSON-able value that depends only on its content (sorted keys)."""
    text = json.dumps(to_jsonable(obj), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def config_hash(config: CellConfig) -> str:
    """Hash of a cell's whole configuration, in which a file the scene names (photographs, a
    mesh, a ground truth) counts by its content, not by where it lies (``content_keys`` of the
    scene's options): the same photographs in another folder give the same cell, and a scene
    that names no file hashes as it always has."""
    form = to_jsonable(config)
    contents = config.scene.content_keys() if hasattr(config.scene, "content_keys") else {}
    if contents:
        form["scene"] = {**form["scene"], **contents}
    return stable_hash(form)
