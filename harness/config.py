"""Sweep files: strict parsing into frozen option dataclasses and grid expansion.

A sweep file is YAML. Any parameter given as a list where one value is expected is a grid axis;
the grid is the Cartesian product of all axes (and of ``seeds``), except that axes named together
in one ``zip`` group vary together. Every problem in a file is collected and reported at once,
each naming the file, the key path (``preprocess[1].clip_limit``), the value and what is accepted;
nothing runs when any is found.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from . import preprocess as _preprocess
from .errors import ConfigError

__all__ = ["ConfigError", "load_sweep", "parse_sweep", "Limits"]

LENGTH_NAMES = ("x1", "x2", "y1", "y2", "z1", "z2")
#: Seeds are 32-bit for COLMAP's random generator.
MAX_SEED = 2**31 - 1
#: A sweep file larger than this is refused before it is parsed.
MAX_FILE_BYTES = 1 << 20
#: Values (scalars, lists and mappings) a sweep document may hold once YAML aliases are expanded.
MAX_DOCUMENT_NODES = 100_000
MAX_DOCUMENT_DEPTH = 32
#: Pixels of one view: 8192 x 8192 is already 0.8 GB of ground-truth positions.
MAX_PIXELS = 8192 * 8192


@dataclass(frozen=True)
class Limits:
    """How large a sweep may be before anything is expanded; raise with --max-cells, --max-views."""

    #: Cells of the grid, seeds included.
    max_cells: int = 10_000
    #: Views of one revolution: 720 is a 0.5-degree step.
    max_views: int = 720


def _num(x: float) -> str:
    """A bound as a person writes it: 2147483647 and 1000000, not 2.14748e+09 and 1e+06."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _show(value: Any, width: int = 60) -> str:
    """``repr`` cut to ``width`` characters, so a message never quotes a megabyte back."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 5] + " ...]"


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


def opt(default: Any, spec: Spec) -> Any:
    return field(default=default, metadata={"spec": spec})


def _odd_positive(v: int) -> str | None:
    return None if v >= 1 and v % 2 == 1 else "expected an odd integer >= 1"


@dataclass(frozen=True, kw_only=True)
class SceneOptions:
    """The subject on the turntable. Lengths are in millimetres, in the object frame."""

    #: ``cuboid``: the calibration cuboid; ``dragonfly``: a pinned dragonfly specimen with two
    #: printed markers on its mount (size_mm does not apply to it).
    type: str = opt("cuboid", Spec(str, choices=("cuboid", "dragonfly"), sweep=False))
    #: Cuboid edge lengths along the object's x, y and z axes (z is up, the turntable axis).
    size_mm: tuple[float, float, float] = opt(
        (60.0, 40.0, 30.0), Spec(float, n=3, lo=1.0, hi=1000.0)
    )
    #: Surface pattern printed on the cuboid's faces: random speckles or band-limited noise.
    texture: str = opt("speckle", Spec(str, choices=("speckle", "noise", "plain")))
    #: Peak-to-peak albedo variation of the pattern, 0 (invisible) to 1 (black on white).
    texture_contrast: float = opt(0.8, Spec(float, lo=0.0, hi=1.0))
    #: Typical feature size of the pattern on the surface.
    texture_scale_mm: float = opt(1.5, Spec(float, lo=0.05, hi=100.0))
    texture_seed: int = opt(0, Spec(int, lo=0, hi=MAX_SEED))
    #: Pattern on the turntable disc, which rotates with the subject.
    turntable_texture: str = opt("speckle", Spec(str, choices=("speckle", "noise", "plain")))
    #: Mean albedo of the subject's surface.
    albedo: float = opt(0.6, Spec(float, lo=0.02, hi=0.98))
    #: Dragonfly: linear RGB albedo of the body (an Aeshna-like dark green by default).
    body_color: tuple[float, float, float] = opt((0.10, 0.26, 0.16), Spec(float, n=3, lo=0.0, hi=0.98))
    #: Dragonfly: 1 keeps body_color; towards 0 the body fades into the white backdrop's albedo,
    #: making the subject harder to separate from it.
    body_contrast: float = opt(1.0, Spec(float, lo=0.0, hi=1.0))
    #: Dragonfly: opacity of the wing membrane between the veins (veins are opaque).
    wing_opacity: float = opt(0.25, Spec(float, lo=0.0, hi=1.0))
    #: Dragonfly: distance between the two markers' centres, and each marker's side.
    marker_distance_mm: float = opt(42.0, Spec(float, lo=5.0, hi=200.0))
    marker_size_mm: float = opt(14.0, Spec(float, lo=2.0, hi=50.0))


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
    overlap: int = opt(3, Spec(int, lo=1, hi=1000))
    camera_model: str = opt(
        "SIMPLE_RADIAL",
        Spec(str, choices=("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV")),
    )
    max_num_features: int = opt(8192, Spec(int, lo=16, hi=1_000_000))
    #: Threads per cell for extraction, matching and mapping. 1 makes RANSAC deterministic.
    num_threads: int = opt(1, Spec(int, lo=1, hi=256))
    sift: tuple = ()
    matching: tuple = ()
    verification: tuple = ()
    mapper: tuple = ()


@dataclass(frozen=True, kw_only=True)
class MeasurementOptions:
    """How lengths are measured on the reconstruction."""

    #: The length the model is scaled to (SfM has no scale); it gets no error of its own.
    reference: str = opt("y1", Spec(str, choices=LENGTH_NAMES))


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
    scene: SceneOptions
    capture: CaptureOptions
    preprocess: tuple[PreprocessStep, ...]
    reconstruction: ReconstructionOptions
    measurement: MeasurementOptions
    seed: int

    def to_dict(self) -> dict:
        return to_jsonable(self)


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its key path in the sweep file and its values in order."""

    path: str
    values: tuple


@dataclass(frozen=True)
class Cell:
    """One point of the grid: the axis values that define it and its resolved configuration."""

    index: int
    axis_values: tuple[tuple[str, Any], ...]
    config: CellConfig

    @property
    def cell_id(self) -> str:
        """Stable folder name a person can read: position in the grid, the swept values, the
        seed and a hash of the full configuration, e.g. ``0003-angle9-clip1.5-s0-a732ee8d``."""
        values = "-".join(f"{_short_name(path)}{_short_value(v)}" for path, v in self.axis_values)
        values = re.sub(r"[^A-Za-z0-9.+x-]", "", values)[:60]
        return "-".join(p for p in (f"{self.index:04d}", values, f"s{self.config.seed}",
                                    config_hash(self.config)[:8]) if p)


#: Short names of swept options in cell folder names (others use their own name, without '_').
_SHORT_NAMES = {"angle_step": "angle", "clip_limit": "clip", "resolution": "res", "texture_contrast": "contrast",
                "body_contrast": "contrast", "max_num_features": "features", "distance_mm": "dist"}


def _short_name(path: str) -> str:
    last = re.split(r"[.\[\]]+", path.strip("]"))[-1]
    return _SHORT_NAMES.get(last, last.replace("_", ""))


def _short_value(v: Any) -> str:
    if isinstance(v, (tuple, list)):
        return "x".join(_short_value(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the raw document (for saving), the axes and the expanded cells."""

    name: str
    source: str
    document: dict
    axes: tuple[Axis, ...]
    seeds: tuple[int, ...]
    cells: tuple[Cell, ...]


# --------------------------------------------------------------------------------------------
# Hashing


def to_jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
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
    return stable_hash(config)


# --------------------------------------------------------------------------------------------
# Parsing


_SECTION_CLASSES = {
    "scene": SceneOptions,
    "capture": CaptureOptions,
    "reconstruction": ReconstructionOptions,
    "measurement": MeasurementOptions,
}
_TOP_KEYS = ("name", "scene", "capture", "preprocess", "reconstruction", "measurement", "seeds", "zip")


class _Parser:
    def __init__(self, source: str):
        self.source = source
        self.problems: list[str] = []
        self.axes: list[Axis] = []

    def problem(self, path: str, message: str) -> None:
        self.problems.append(f"{self.source}: {path}: {message}")

    def value(self, path: str, raw: Any, spec: Spec) -> Any:
        """Check one option's value; a list where one value is expected is an axis."""
        is_axis = isinstance(raw, list) and (
            spec.n is None or (raw and all(isinstance(v, (list, tuple)) for v in raw))
        )
        if is_axis:
            if not spec.sweep:
                self.problem(path, f"{_show(raw)} cannot be swept; expected {spec.accepted()}")
                return None
            if not raw:
                self.problem(path, "an empty list sweeps nothing; give at least one value")
                return None
            values = []
            for i, v in enumerate(raw):
                c, why = spec.coerce(v)
                if why:
                    self.problem(f"{path}[{i}]", f"{_show(v)} is not accepted; {why}")
                values.append(c)
            if len(values) == 1:
                return values[0]
            self.axes.append(Axis(path, tuple(values)))
            return values[0]
        c, why = spec.coerce(raw)
        if why:
            self.problem(path, f"{_show(raw)} is not accepted; {why}")
        return c

    def section(self, cls: type, raw: Any, path: str) -> dict:
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            self.problem(path, f"{_show(raw)} is not accepted; expected a mapping of options")
            return {}
        fields = {f.name: f for f in dataclasses.fields(cls)}
        out: dict[str, Any] = {}
        for key, v in raw.items():
            if key not in fields:
                self.problem(
                    f"{path}.{key}",
                    f"unknown key {key!r}; accepted: {', '.join(sorted(fields))}",
                )
                continue
            f = fields[key]
            if "spec" in f.metadata:
                out[key] = self.value(f"{path}.{key}", v, f.metadata["spec"])
            elif cls is ReconstructionOptions and key in _PYCOLMAP_SECTIONS:
                out[key] = self.pycolmap_section(f"{path}.{key}", v, _PYCOLMAP_SECTIONS[key])
        return out

    def pycolmap_section(self, path: str, raw: Any, class_name: str) -> dict:
        """Check free-form pycolmap options against the real pycolmap options object."""
        if not isinstance(raw, dict):
            self.problem(path, f"{_show(raw)} is not accepted; expected a mapping of {class_name} options")
            return {}
        import pycolmap

        probe = getattr(pycolmap, class_name)()
        allowed = sorted(
            n for n in dir(probe)
            if not n.startswith("_") and isinstance(getattr(probe, n), (bool, int, float, str))
        )
        out = {}
        for key, v in raw.items():
            if key not in allowed:
                self.problem(
                    f"{path}.{key}",
                    f"unknown pycolmap {class_name} option {key!r}; accepted: {', '.join(allowed)}",
                )
                continue
            kind = type(getattr(probe, key))
            n_axes = len(self.axes)
            checked = self.value(f"{path}.{key}", v, _PYCOLMAP_BOUNDS.get((class_name, key), Spec(kind)))
            swept = self.axes[-1].values if len(self.axes) > n_axes else (checked,)
            for value in swept:
                why = None if value is None else _pycolmap_rejects(class_name, key, value)
                if why:
                    self.problem(f"{path}.{key}", f"{_show(value)} rejected by pycolmap: {why}")
            out[key] = checked
        return out

    def preprocess(self, raw: Any) -> list[dict]:
        if raw is None:
            return []
        if not isinstance(raw, list):
            self.problem("preprocess", f"{_show(raw)} is not accepted; expected a list of operations")
            return []
        steps = []
        for i, item in enumerate(raw):
            path = f"preprocess[{i}]"
            if not isinstance(item, dict) or "op" not in item:
                self.problem(path, f"{_show(item)} is not accepted; expected a mapping with an 'op' key")
                continue
            name = item["op"]
            op = _preprocess.OPS.get(name) if isinstance(name, str) else None
            if op is None:
                self.problem(
                    f"{path}.op",
                    f"unknown operation {_show(name)}; accepted: {', '.join(sorted(_preprocess.OPS))}",
                )
                continue
            params: dict[str, Any] = {}
            for key, v in item.items():
                if key == "op":
                    continue
                if key not in op.params:
                    self.problem(
                        f"{path}.{key}",
                        f"unknown parameter {key!r} of {name}; accepted: {', '.join(op.params)}",
                    )
                    continue
                params[key] = self.value(f"{path}.{key}", v, _op_spec(op.params[key]))
            for key, p in op.params.items():
                if key not in params:
                    if p.required:
                        self.problem(f"{path}.{key}", f"missing; {name} needs {key} ({p.accepted_text()})")
                    else:
                        params[key] = p.default
            steps.append({"op": name, **params})
        return steps


#: Ranges for pycolmap options that have no ``check()`` of their own (TwoViewGeometryOptions).
_PYCOLMAP_BOUNDS = {
    ("TwoViewGeometryOptions", "min_num_inliers"): Spec(int, lo=0, hi=1_000_000),
    ("TwoViewGeometryOptions", "min_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "min_E_F_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "max_H_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "watermark_min_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "watermark_border_size"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "watermark_detection_max_error"): Spec(float, lo=0.0, lo_open=True, hi=1e4),
    ("TwoViewGeometryOptions", "stationary_matches_max_error"): Spec(float, lo=0.0, lo_open=True, hi=1e4),
}


def _pycolmap_rejects(class_name: str, key: str, value: Any) -> str | None:
    """Why pycolmap refuses ``key = value`` on a fresh ``class_name`` (None when it accepts).

    Setting the attribute checks its type; the object's own ``check()`` (COLMAP's option
    validation, where it exists) checks its range, and its log line says what failed.
    """
    import pycolmap

    probe = getattr(pycolmap, class_name)()
    try:
        setattr(probe, key, value)
    except (TypeError, ValueError, OverflowError) as exc:
        return str(exc).splitlines()[0][:200]
    if not hasattr(probe, "check"):
        return None
    import tempfile

    from .reconstruct import redirect_native_stderr

    with tempfile.TemporaryDirectory(prefix="harness-check-") as tmp:
        log = Path(tmp) / "check.log"
        with redirect_native_stderr(log):
            ok = probe.check()
        text = log.read_text(errors="replace")
    if ok:
        return None
    failed = re.findall(r"Check failed: (.*)", text)
    return failed[0].strip() if failed else f"{class_name}.check() failed"


def _op_spec(p: "_preprocess.Param") -> Spec:
    check = None
    if p.odd:
        check = _odd_positive
    if p.signed_odd:
        check = lambda v: None if v % 2 == 1 or v % 2 == -1 else "expected an odd integer (negative: low pass, positive: high pass)"  # noqa: E731
    return Spec(p.kind, n=p.n, lo=p.lo, hi=p.hi, lo_open=p.lo_open, hi_open=p.hi_open,
                choices=p.choices, check=check)


class StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader (no Python objects), stricter where a sweep file needs it: a
    repeated key is an error instead of the last one silently winning, and ``1e-3`` is a number
    (YAML 1.2) instead of the string YAML 1.1 makes of it."""


def _mapping_without_duplicates(loader: StrictLoader, node, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {_show(key)} (first given on line {seen[key]})", key_node.start_mark)
            seen[key] = key_node.start_mark.line + 1
        except TypeError:  # an unhashable key; construct_mapping reports it
            continue
    return loader.construct_mapping(node, deep=deep)


StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def load_yaml(text: str) -> Any:
    """Parse YAML text with :class:`StrictLoader`; raises ``yaml.YAMLError``."""
    return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - StrictLoader is a SafeLoader


def check_size(document: Any, source: str, max_nodes: int = MAX_DOCUMENT_NODES,
               max_depth: int = MAX_DOCUMENT_DEPTH) -> None:
    """Refuse a document that expands (YAML aliases share nodes) past ``max_nodes`` values or
    nests deeper than ``max_depth``, before anything walks it for real."""
    count = 0
    stack = [(document, 0)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > max_nodes:
            raise ConfigError([f"{source}: expands to more than {max_nodes} values (YAML anchors and "
                               f"aliases are expanded); a sweep file is a few dozen options"])
        if depth > max_depth:
            raise ConfigError([f"{source}: nested deeper than {max_depth} levels"])
        if isinstance(node, dict):
            stack.extend((v, depth + 1) for kv in node.items() for v in kv)
        elif isinstance(node, list):
            stack.extend((v, depth + 1) for v in node)


_KEY_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*|\[\d+\])*")


def apply_overrides(document: Any, overrides: list[str], source: str = "--set") -> Any:
    """Apply command-line ``KEY.PATH=YAML`` overrides to a loaded sweep document.

    The layers are fixed: built-in defaults < the sweep file < these overrides, e.g.
    ``capture.resolution=[640, 480]``, ``seeds=[0]``, ``preprocess[0].kernel=3``,
    ``name=angle-640``. The result is validated like any sweep file.
    """
    import copy

    doc = copy.deepcopy(document) if isinstance(document, dict) else {}
    problems = []
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            problems.append(f"{source} {_show(item)}: expected KEY.PATH=VALUE, e.g. capture.resolution=[640,480]")
            continue
        if not _KEY_PATH.fullmatch(key.strip()):
            problems.append(f"{source} {_show(item)}: {_show(key)} is not a key path; expected names joined "
                            f"by '.' with [N] for list items, e.g. capture.angle_step or preprocess[0].kernel")
            continue
        key = key.strip()
        try:
            value = load_yaml(text)
            check_size(value, f"{source} {_show(item)}")
        except yaml.YAMLError as exc:
            problems.append(f"{source} {_show(item)}: value is not valid YAML: {' '.join(str(exc).split())}")
            continue
        tokens = re.findall(r"[^.\[\]]+|\[\d+\]", key)
        node, ok = doc, True
        for tok, nxt in zip(tokens, tokens[1:] + [None]):
            index = int(tok[1:-1]) if tok.startswith("[") else None
            if nxt is None:
                break
            if index is not None:
                if not isinstance(node, list) or index >= len(node):
                    problems.append(f"{source} {_show(item)}: {tok} is not in the sweep file")
                    ok = False
                    break
                node = node[index]
            else:
                if not isinstance(node, dict):
                    problems.append(f"{source} {_show(item)}: {tok} is not a section")
                    ok = False
                    break
                node = node.setdefault(tok, {} if not nxt.startswith("[") else [])
        if not ok:
            continue
        last = tokens[-1]
        if last.startswith("["):
            i = int(last[1:-1])
            if not isinstance(node, list) or i >= len(node):
                problems.append(f"{source} {_show(item)}: {last} is not in the sweep file")
                continue
            node[i] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            problems.append(f"{source} {_show(item)}: {last} is not in a section")
    if problems:
        raise ConfigError(problems)
    return doc


def load_sweep(path: str | Path, overrides: list[str] | None = None, limits: Limits | None = None) -> Sweep:
    """Read and validate a sweep file (with optional ``--set`` overrides, see
    :func:`apply_overrides`); raise :class:`ConfigError` listing every problem."""
    path = Path(path)
    try:
        if path.is_dir():
            raise ConfigError([f"{path}: is a folder; expected a sweep file (YAML)"])
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError([f"{path}: {size} bytes; a sweep file is at most {MAX_FILE_BYTES} bytes"])
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror}"]) from None
    except UnicodeDecodeError as exc:
        raise ConfigError([f"{path}: not UTF-8 text (byte {exc.start}); a sweep file is YAML"]) from None
    try:
        document = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError([f"{path}: not valid YAML: {' '.join(str(exc).split())}"]) from None
    check_size(document, str(path))
    if overrides:
        document = apply_overrides(document, overrides)
    return parse_sweep(document, source=str(path), limits=limits)


def grid_size(axes: tuple[Axis, ...], groups: list[list[str]], n_seeds: int) -> int:
    """Cells the grid expands to, counted without expanding it (a zip group is one factor)."""
    grouped = {q: g[0] for g in groups for q in g}
    n = n_seeds
    for axis in axes:
        if grouped.get(axis.path, axis.path) == axis.path:
            n *= len(axis.values)
    return n


def parse_sweep(document: Any, source: str = "<sweep>", limits: Limits | None = None) -> Sweep:
    """Validate a sweep document (already loaded from YAML) and expand its grid.

    Refuses, before expanding, a grid of more than ``limits.max_cells`` cells or an angle step
    of more than ``limits.max_views`` views.
    """
    limits = limits or Limits()
    p = _Parser(source)
    if not isinstance(document, dict):
        raise ConfigError([f"{source}: expected a mapping at the top level, got {type(document).__name__}"])
    check_size(document, source)
    for key in document:
        if key not in _TOP_KEYS:
            p.problem(str(key), f"unknown key {_show(key)}; accepted: {', '.join(_TOP_KEYS)}")
    name = document.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", name or ""):
        p.problem("name", f"{_show(name)} is not accepted; expected a name of up to 100 letters, digits, "
                          f"'_', '.', '-'")
    if not isinstance(document.get("scene"), dict):
        p.problem("scene", "missing or empty; a sweep needs a scene with a type, e.g. {type: cuboid}")
    tree: dict[str, Any] = {}
    for key, cls in _SECTION_CLASSES.items():
        tree[key] = p.section(cls, document.get(key), key)
    if isinstance(document.get("scene"), dict) and "type" not in document["scene"]:
        p.problem("scene.type", "missing; accepted: 'cuboid', 'dragonfly'")
    tree["preprocess"] = p.preprocess(document.get("preprocess"))

    seeds_raw = document.get("seeds", [0])
    if isinstance(seeds_raw, int) and not isinstance(seeds_raw, bool):
        seeds_raw = [seeds_raw]
    seeds: list[int] = []
    if not isinstance(seeds_raw, list) or not seeds_raw:
        p.problem("seeds", f"{_show(seeds_raw)} is not accepted; expected a non-empty list of integers "
                           f"in [0, {MAX_SEED}]")
    else:
        for i, s in enumerate(seeds_raw):
            c, why = Spec(int, lo=0, hi=MAX_SEED).coerce(s)
            if why:
                p.problem(f"seeds[{i}]", f"{_show(s)} is not accepted; {why}")
            else:
                seeds.append(c)
        if len(set(seeds)) != len(seeds):
            p.problem("seeds", f"{_show(seeds_raw)} repeats a seed; each seed must be distinct")

    groups = _zip_groups(p, document.get("zip"))
    _check_work(p, tree, limits)
    if p.problems:
        raise ConfigError(p.problems)
    n_cells = grid_size(tuple(p.axes), groups, len(seeds))
    if n_cells > limits.max_cells:
        sizes = " x ".join(f"{len(a.values)} ({a.path})" for a in p.axes) or "1"
        raise ConfigError([f"{source}: the grid has {n_cells} cells ({sizes} x {len(seeds)} seeds), over the "
                           f"limit of {limits.max_cells}; make it smaller, zip axes that vary together, or "
                           f"raise the limit with --max-cells {n_cells}"])

    cells = _expand(name, tree, tuple(p.axes), groups, seeds)
    for cell in cells:
        sc = cell.config.scene
        if sc.type == "dragonfly" and sc.marker_size_mm >= 0.8 * sc.marker_distance_mm:
            raise ConfigError([f"{source}: scene.marker_size_mm {sc.marker_size_mm:g} must be under 0.8 x "
                               f"marker_distance_mm ({sc.marker_distance_mm:g}) so the markers' inner "
                               f"edges stay apart"])
    return Sweep(name=name, source=source, document=document, axes=tuple(p.axes),
                 seeds=tuple(seeds), cells=cells)


def _values(p: _Parser, tree: dict, path: str, default: Any) -> list:
    """Every value the option at ``path`` takes in the grid (its axis, or its one value)."""
    for axis in p.axes:
        if axis.path == path:
            return list(axis.values)
    section, key = path.split(".")
    value = tree.get(section, {}).get(key, default)
    return [default if value is None else value]


def _check_work(p: _Parser, tree: dict, limits: Limits) -> None:
    """Options that are each in range but together imply work no machine should start."""
    defaults = CaptureOptions()
    for step in _values(p, tree, "capture.angle_step", defaults.angle_step):
        if isinstance(step, (int, float)) and step > 0:
            views = CaptureOptions(angle_step=float(step)).n_views
            if views > limits.max_views:
                p.problem("capture.angle_step", f"{step:g} degrees gives {views} views per revolution, over the "
                                                f"limit of {limits.max_views} (a {360 / limits.max_views:g}-degree "
                                                f"step); raise it with --max-views {views}")
    resolutions = [r for r in _values(p, tree, "capture.resolution", defaults.resolution)
                   if isinstance(r, tuple) and len(r) == 2 and all(isinstance(v, int) for v in r)]
    shrink = 1.0  # the smallest size the chain's resize steps can give
    for i, step in enumerate(tree.get("preprocess", [])):
        if step.get("op") == "resize":
            path = f"preprocess[{i}].factor"
            factors = next((list(a.values) for a in p.axes if a.path == path), [step.get("factor")])
            factors = [f for f in factors if isinstance(f, (int, float))]
            if factors:
                shrink *= min(factors)
                if resolutions and min(min(r) for r in resolutions) * shrink < 16:
                    p.problem(path, f"{min(factors):g} shrinks a {min(min(r) for r in resolutions)}-pixel side below "
                                    f"16 pixels (where no feature can be found); raise the factor or the resolution")
                    break
    for res in resolutions:
        if res[0] * res[1] > MAX_PIXELS:
            p.problem("capture.resolution", f"{list(res)} is {res[0] * res[1] / 1e6:.0f} Mpx per view, over the "
                                            f"limit of {MAX_PIXELS / 1e6:.0f} Mpx")


def _zip_groups(p: _Parser, raw: Any) -> list[list[str]]:
    if raw is None:
        return []
    if not isinstance(raw, list) or not all(isinstance(g, list) for g in raw):
        p.problem("zip", f"{_show(raw)} is not accepted; expected a list of lists of key paths")
        return []
    by_path = {a.path: a for a in p.axes}
    seen: set[str] = set()
    groups = []
    for gi, group in enumerate(raw):
        for path in group:
            if path not in by_path:
                p.problem(
                    f"zip[{gi}]",
                    f"{path!r} is not a swept key path; swept: {', '.join(by_path) or 'none'}",
                )
            elif path in seen:
                p.problem(f"zip[{gi}]", f"{path!r} is in more than one zip group")
            seen.add(path)
        lengths = {len(by_path[q].values) for q in group if q in by_path}
        if len(lengths) > 1:
            p.problem(f"zip[{gi}]", f"axes zipped together must have equal lengths, got {sorted(lengths)}")
        groups.append(list(group))
    return groups


def _set_path(tree: dict, path: str, value: Any) -> None:
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    node: Any = tree
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    last = parts[-1]
    if last.startswith("["):
        node[int(last[1:-1])] = value
    else:
        node[last] = value


def _build(name: str, tree: dict, seed: int) -> CellConfig:
    rec = dict(tree["reconstruction"])
    for key in _PYCOLMAP_SECTIONS:
        rec[key] = tuple(sorted(rec.get(key, {}).items()))
    return CellConfig(
        name=name,
        scene=SceneOptions(**tree["scene"]),
        capture=CaptureOptions(**tree["capture"]),
        preprocess=tuple(
            PreprocessStep(op=s["op"], params=tuple((k, v) for k, v in s.items() if k != "op"))
            for s in tree["preprocess"]
        ),
        reconstruction=ReconstructionOptions(**rec),
        measurement=MeasurementOptions(**tree["measurement"]),
        seed=seed,
    )


def _expand(name: str, tree: dict, axes: tuple[Axis, ...], groups: list[list[str]],
            seeds: list[int]) -> tuple[Cell, ...]:
    by_path = {a.path: a for a in axes}
    grouped = {q for g in groups for q in g}
    # Each factor is a list of assignments {path: value}; the grid is their product, in the
    # order the axes appear in the file, seeds varying fastest.
    factors: list[list[dict[str, Any]]] = []
    for axis in axes:
        if axis.path in grouped:
            group = next(g for g in groups if axis.path in g)
            if axis.path != group[0] and group[0] in by_path:
                continue
            factors.append([
                {q: by_path[q].values[i] for q in group}
                for i in range(len(by_path[group[0]].values))
            ])
        else:
            factors.append([{axis.path: v} for v in axis.values])
    cells = []
    for index, combo in enumerate(itertools.product(*factors, [{"seeds": s} for s in seeds])):
        assignment: dict[str, Any] = {}
        for part in combo:
            assignment.update(part)
        seed = assignment.pop("seeds")
        concrete = copy.deepcopy(tree)
        for path, value in assignment.items():
            _set_path(concrete, path, value)
        cells.append(Cell(index=index, axis_values=tuple(assignment.items()),
                          config=_build(name, concrete, seed)))
    return tuple(cells)
