"""Sweep files: strict parsing into frozen option dataclasses and grid expansion.

A sweep file is YAML. Its ``scene:`` is a subject's options inline (``{type: cuboid, ...}``), a
scene file (``scenes/cuboid-paper.yaml``, a preset), or a preset with overrides
(``{preset: scenes/dragonfly-paper.yaml, body_contrast: [0.5, 1.0]}``); the subject named by
``type`` (see :mod:`harness.subjects`) checks its own options. Any parameter given as a list
where one value is expected is a grid axis; the grid is the Cartesian product of all axes (and
of ``seeds``), except that axes named together in one ``zip`` group vary together. Every problem
in a file is collected and reported at once, each naming the file, the key path
(``preprocess[1].clip_limit``), the value and what is accepted; nothing runs when any is found.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from . import logger
from . import preprocess as _preprocess
from .errors import ConfigError
from .options import (_PYCOLMAP_SECTIONS, MAX_SEED, CaptureOptions, CellConfig, DenseOptions, MeasurementOptions, PreprocessStep,
                      ReconstructionOptions, Spec, config_hash)
from .subjects import SubjectError, SubjectOptions, get_subject, other_subjects_with
from .subjects import accepted as accepted_subjects

__all__ = ["ConfigError", "load_sweep", "parse_sweep", "Limits"]

#: A sweep file larger than this is refused before it is parsed.
MAX_FILE_BYTES = 1 << 20
#: Values (scalars, lists and mappings) a sweep document may hold once YAML aliases are expanded.
MAX_DOCUMENT_NODES = 100_000
MAX_DOCUMENT_DEPTH = 32
#: Pixels of one view: 8192 x 8192 is already 0.8 GB of ground-truth positions.
MAX_PIXELS = 8192 * 8192
#: The shipped scene presets (the project's top-level scenes/ folder).
SCENES_DIR = Path(__file__).resolve().parents[1] / "scenes"
#: The shipped rig presets (``rig: paper`` reads rigs/paper.yaml).
RIGS_DIR = SCENES_DIR.parent / "rigs"


@dataclass(frozen=True)
class Limits:
    """How large a sweep may be before anything is expanded; raise with --max-cells, --max-views."""

    #: Cells of the grid, seeds included.
    max_cells: int = 10_000
    #: Views of one revolution: 720 is a 0.5-degree step.
    max_views: int = 720



def _show(value: Any, width: int = 60) -> str:
    """``repr`` cut to ``width`` characters, so a message never quotes a megabyte back."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 5] + " ...]"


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
                "body_contrast": "contrast", "max_num_features": "features", "distance_mm": "dist",
                "scene": ""}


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



    @property
    def grid(self) -> "Grid":
        """What analysing this sweep's results needs of it."""
        return Grid(self.name, self.seeds, self.axes,
                    tuple(tuple(g) for g in (self.document.get("zip") or [])))


#: A swept key path as a sweep file writes it (``preprocess[1].clip_limit``, ``scene``).
KEY_PATH = re.compile(r"[A-Za-z_]\w{0,63}(?:\[\d{1,4}\])?(?:\.[A-Za-z_]\w{0,63}(?:\[\d{1,4}\])?){0,7}")


@dataclass(frozen=True)
class Grid:
    """What a results folder's analysis needs of the sweep that made it: its name, seeds, axes
    (key paths and values, in sweep order) and zip groups. Saved beside the table as
    ``grid.json`` so that reading results needs no subject, no preset and no code."""

    name: str
    seeds: tuple[int, ...]
    axes: tuple[Axis, ...]
    zip: tuple[tuple[str, ...], ...] = ()

    def to_json(self) -> dict:
        from .options import to_jsonable

        return {"name": self.name, "seeds": list(self.seeds), "zip": [list(g) for g in self.zip],
                "axes": [{"path": a.path, "values": to_jsonable(list(a.values))} for a in self.axes]}

    @classmethod
    def from_json(cls, data: Any, source: str) -> "Grid":
        """A grid from its JSON form; ConfigError naming ``source`` when it is not one."""
        def bad(what: str) -> ConfigError:
            return ConfigError([f"{source}: not a sweep's grid ({what}); rerun `harness sweep` to rewrite it"])

        if not isinstance(data, dict):
            raise bad("not a JSON object")
        name, seeds, axes, groups = data.get("name"), data.get("seeds"), data.get("axes"), data.get("zip", [])
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", name):
            raise bad("no sweep name")
        if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
            raise bad("seeds are not integers")
        if not isinstance(axes, list) or not all(
                isinstance(a, dict) and isinstance(a.get("path"), str) and KEY_PATH.fullmatch(a["path"])
                and isinstance(a.get("values"), list) and a["values"] for a in axes):
            raise bad("axes are not key paths with values")
        if not isinstance(groups, list) or not all(
                isinstance(g, list) and all(isinstance(q, str) and KEY_PATH.fullmatch(q) for q in g) for g in groups):
            raise bad("zip groups are not lists of key paths")

        def frozen(v):
            return tuple(frozen(x) for x in v) if isinstance(v, list) else v

        return cls(name, tuple(seeds), tuple(Axis(a["path"], tuple(frozen(v) for v in a["values"])) for a in axes),
                   tuple(tuple(g) for g in groups))


# --------------------------------------------------------------------------------------------
# Parsing


_SECTION_CLASSES = {
    "capture": CaptureOptions,
    "reconstruction": ReconstructionOptions,
    "measurement": MeasurementOptions,
    "dense": DenseOptions,
}
_TOP_KEYS = ("name", "rig", "scene", "capture", "preprocess", "reconstruction", "dense", "measurement", "seeds", "zip")
#: What a rig file holds (see :meth:`_Parser.rig`).
_RIG_KEYS = ("description", "capture", "scene", "subjects")
#: Pairs of capture options of which a sweep sets one: the second replaces the first.
_LENS_PAIRS = (("fov_deg", "focal_length_mm"), ("aperture_mm", "f_number"))


class _Parser:
    def __init__(self, source: str, base: Path | None = None):
        self.source = source
        self.base = base
        self.scenes: dict[str, dict] = {}  # a list of scenes, by label
        self.problems: list[str] = []
        self.axes: list[Axis] = []
        #: The rig the sweep names: its name, file, and options (see :meth:`rig`).
        self.rig_name, self.rig_path, self.rig_doc = "clean", "", {}
        self.rig_found: Path | None = None
        #: The names of the subjects this sweep's scenes are (a rig's subjects: are checked against them).
        self.subject_names: set[str] = set()

    def check_rig_subjects(self) -> None:
        """A rig's ``subjects:`` key that names no rendered built-in and none of this sweep's
        subjects is a typo (``cubiod``) whose settings would silently not apply: refused."""
        from .subjects import BUILTIN

        accepted = [n for n in BUILTIN if get_subject(n).rendered] + sorted(self.subject_names - set(BUILTIN))
        for key in self.rig_doc.get("subjects", {}):
            if key not in accepted:
                self.problem("rig", f"{self.rig_found}: subjects.{key}: not a rendered subject's name; accepted: "
                                    f"{', '.join(accepted)}")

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

    def section(self, cls: type, raw: Any, path: str, origin: dict[str, str] | None = None,
                subject: str | None = None) -> dict:
        """Check a section's keys and values against option dataclass ``cls``. ``origin`` names
        the file a key came from (a scene preset); ``subject`` the scene's, for hints."""
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            self.problem(path, f"{_show(raw)} is not accepted; expected a mapping of options")
            return {}
        fields = {f.name: f for f in dataclasses.fields(cls)}
        out: dict[str, Any] = {}
        problems = len(self.problems)
        for key, v in raw.items():
            if key not in fields:
                others = other_subjects_with(str(key), subject) if subject else []
                hint = f" ({key} is an option of the {' and the '.join(others)}, not of this {subject})" if others else ""
                self.problem(
                    f"{path}.{key}",
                    f"unknown key {_show(key)}{hint}; accepted: {', '.join(sorted(fields))}",
                )
                continue
            f = fields[key]
            if "spec" in f.metadata:
                out[key] = self.value(f"{path}.{key}", v, f.metadata["spec"])
            elif cls is ReconstructionOptions and key in _PYCOLMAP_SECTIONS:
                out[key] = self.pycolmap_section(f"{path}.{key}", v, _PYCOLMAP_SECTIONS[key])
            elif f.metadata.get("targets"):  # a preset's targets file is found beside the preset
                where = Path(origin[key]).parent if origin and key in origin else self.base
                out[key] = self.targets(f"{path}.{key}", v, where)
            elif f.metadata.get("spheres"):
                out[key] = self.spheres(f"{path}.{key}", v)
            elif f.metadata.get("truth"):  # a photograph set's calibrated cameras, found beside the file
                where = Path(origin[key]).parent if origin and key in origin else self.base
                out[key] = self.truth(f"{path}.{key}", v, where)
        if origin:  # say where a preset's key was set
            for i in range(problems, len(self.problems)):
                m = re.match(re.escape(f"{self.source}: {path}.") + r"([A-Za-z_0-9]+)", self.problems[i])
                if m and m.group(1) in origin:
                    self.problems[i] += f" (set in {origin[m.group(1)]})"
        return out

    def scene(self, raw: Any, base: Path | None) -> tuple[dict, dict | None]:
        """The scene section: ``(checked options with their type, the section with any preset
        expanded)``; the subject named by ``type`` checks its own options."""
        if raw is None or raw == {} or raw == [] or raw == "":
            self.problem("scene", "missing or empty; a sweep needs a scene: a subject's options with a type "
                                  "(e.g. {type: cuboid}) or a preset (e.g. scenes/cuboid-paper.yaml)")
            return {}, None
        if isinstance(raw, str):
            raw = {"preset": raw}
        if not isinstance(raw, dict):
            self.problem("scene", f"{_show(raw)} is not accepted; expected a mapping of a subject's options "
                                  f"or the path of a scene file")
            return {}, None
        merged, origin = dict(raw), {}
        if "preset" in merged:
            preset = self.preset(merged.pop("preset"), base)
            if preset is None:
                return {}, None
            doc, where = preset
            origin = {k: where for k in doc if k not in merged}
            merged = {**doc, **merged}
        kind = merged.get("type")
        if kind is None:
            self.problem("scene.type", f"missing; accepted: {accepted_subjects()}")
            return {}, merged
        if not isinstance(kind, (str, list)):
            self.problem("scene.type", f"{_show(kind)} is not accepted; accepted: {accepted_subjects()}")
            return {}, merged
        if isinstance(kind, list):
            self.problem("scene.type", f"{_show(kind)} cannot be swept; to run the grid on several "
                                       f"subjects, list whole scenes: scene: [{{type: cuboid}}, {{type: dragonfly}}]")
            return {}, merged
        try:
            cls = get_subject(kind)
        except SubjectError as exc:
            self.problem("scene.type", str(exc) + (f" (set in {origin['type']})" if "type" in origin else ""))
            return {}, merged
        self.subject_names.add(cls.name)
        if cls.rendered:
            # The rig's finish of the subject (its material, the cuboid printed) over the scene
            # file, beneath what the sweep sets itself.
            finish = {**self.rig_doc.get("scene", {}), **self.rig_doc.get("subjects", {}).get(cls.name, {})}
            for key, value in finish.items():
                if key not in raw:
                    merged[key], origin[key] = value, self.rig_path
        out = self.section(cls.Options, merged, "scene", origin, subject=cls.name or str(kind))
        for key in getattr(cls, "path_options", ()):  # files a subject reads, relative to the sweep file
            if isinstance(out.get(key), str) and out[key]:
                where = Path(origin[key]).parent if key in origin else self.base
                out[key] = merged[key] = str(find_path(out[key], where))
        if not cls.rendered:
            from .subjects.photos import RENDER_ONLY_SCENE_KEYS

            for key in RENDER_ONLY_SCENE_KEYS:
                if key in merged:
                    self.problem(f"scene.{key}", f"photographs are not rendered; {key} describes a render "
                                                 f"(remove it from a {cls.name} scene)")
        if out.get("targets") is not None:  # the saved sweep carries its targets inline
            from .options import to_jsonable

            merged["targets"] = to_jsonable(out["targets"])
        if out.get("truth") is not None:  # and its truth with absolute paths
            from .options import to_jsonable

            merged["truth"] = to_jsonable(out["truth"])
        return out, merged

    def spheres(self, path: str, raw: Any) -> tuple:
        """Calibrated spheres, each ``{centre_mm: [x, y, z], diameter_mm: d}``, as a tuple of
        ``(x, y, z, d)``; () (with the problems noted) when not valid."""
        if raw is None:
            return ()
        if not isinstance(raw, list):
            self.problem(path, f"{_show(raw)} is not accepted; expected a list of spheres, each "
                               f"{{centre_mm: [x, y, z], diameter_mm: d}}")
            return ()
        out = []
        for i, s in enumerate(raw):
            where = f"{path}[{i}]"
            if not isinstance(s, dict) or set(s) != {"centre_mm", "diameter_mm"}:
                self.problem(where, f"{_show(s)} is not accepted; expected {{centre_mm: [x, y, z], diameter_mm: d}}")
                continue
            centre, why = Spec(float, n=3, lo=-1000.0, hi=1000.0).coerce(s["centre_mm"])
            if why:
                self.problem(f"{where}.centre_mm", f"{_show(s['centre_mm'])} is not accepted; {why}")
                continue
            d, why = Spec(float, lo=0.1, hi=1000.0).coerce(s["diameter_mm"])
            if why:
                self.problem(f"{where}.diameter_mm", f"{_show(s['diameter_mm'])} is not accepted; {why}")
                continue
            out.append((*centre, d))
        return tuple(out)

    def truth(self, path: str, raw: Any, base: Path | None):
        """``{model: DIR, units: m | cm | mm, cloud: FILE}`` (or just the model's folder) as a
        :class:`~harness.subjects.photos.TruthSource` with absolute paths; None (with the
        problems noted) when it is not one. The model itself is read by the subject's check."""
        from .subjects.photos import TRUTH_KEYS, TruthSource
        from .truth import UNITS

        if raw is None:
            return None
        if isinstance(raw, str):
            raw = {"model": raw}
        if not isinstance(raw, dict):
            self.problem(path, f"{_show(raw)} is not accepted; expected {{model: DIR, units: m, cloud: FILE}}")
            return None
        bad = False
        for key in raw:
            if key not in TRUTH_KEYS:
                self.problem(f"{path}.{key}", f"unknown key {_show(key)}; accepted: {', '.join(TRUTH_KEYS)}")
                bad = True
        model, units, cloud = raw.get("model"), raw.get("units", "m"), raw.get("cloud", "")
        if not isinstance(model, str) or not model.strip():
            self.problem(f"{path}.model", f"{_show(model)} is not accepted; expected the folder of a COLMAP model "
                                          f"of the true cameras")
            bad = True
        if units not in UNITS:
            self.problem(f"{path}.units", f"{_show(units)} is not accepted; expected one of {', '.join(UNITS)}")
            bad = True
        if not isinstance(cloud, str):
            self.problem(f"{path}.cloud", f"{_show(cloud)} is not accepted; expected the path of a PLY scan")
            bad = True
        if bad:
            return None
        return TruthSource(str(find_path(model, base)), units, str(find_path(cloud, base)) if cloud else "")

    def targets(self, path: str, raw: Any, base: Path | None):
        """A targets file by path (looked up like a preset, and in scenes/targets/) or inline;
        None (with the problems noted) when it is not valid."""
        from .targets import load_targets, parse_targets

        if raw is None:
            return None
        try:
            if isinstance(raw, dict):
                return parse_targets(raw, f"{self.source}: {path}")
            if isinstance(raw, str) and raw.strip():
                found = find_preset(raw, base, SCENES_DIR / "targets")
                if found is None:
                    self.problem(path, f"{_show(raw)}: no such targets file (looked beside the sweep file, in "
                                       f"the current folder and in {SCENES_DIR / 'targets'})")
                    return None
                return load_targets(found)
        except ConfigError as exc:
            self.problems.extend(m if m.startswith(self.source) else f"{self.source}: {path}: {m}"
                                 for m in exc.problems)
            return None
        self.problem(path, f"{_show(raw)} is not accepted; expected the path of a targets file or its mapping "
                           f"(dictionary, markers, bars, reference)")
        return None

    def rig(self, ref: Any, base: Path | None) -> None:
        """Read the rig preset ``ref`` names (``rig: paper``: rigs/paper.yaml, or a path): its
        ``capture:`` options, its ``scene:`` options every subject has (a material) and its
        ``subjects:`` options by subject type (``cuboid: {texture: printed}``). A sweep's own
        ``capture:`` and ``scene:`` keys override the rig's, and the rig's override its scene
        file's. Without ``rig:`` a sweep is ``clean``: today's rig, every option at its default."""
        if ref is None or ref == "clean":
            found = find_preset("clean", base, RIGS_DIR)
        elif isinstance(ref, str) and re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_./-]{0,199}", ref):
            found = find_preset(ref, base, RIGS_DIR)
        else:
            hint = "; a rig cannot be swept: run one sweep per rig" if isinstance(ref, list) else ""
            self.problem("rig", f"{_show(ref)} is not accepted; expected a rig's name (clean, paper) or the path "
                                f"of a rig file{hint}")
            return
        if found is None:
            if ref is None:
                return  # no clean.yaml shipped: the defaults are the clean rig
            shipped = sorted(q.stem for q in RIGS_DIR.glob("*.yaml")) if RIGS_DIR.is_dir() else []
            self.problem("rig", f"{_show(ref)}: no such rig (looked beside the sweep file, in the current folder "
                                f"and in {RIGS_DIR}); shipped rigs: {', '.join(shipped) or 'none'}")
            return
        try:
            doc = read_yaml_file(found, "a rig file")
        except ConfigError as exc:
            self.problems.extend(f"{self.source}: rig: {m}" for m in exc.problems)
            return
        where = f"rig {found}"
        if doc is None:
            doc = {}
        if not isinstance(doc, dict):
            self.problem("rig", f"{found}: expected a mapping with {', '.join(_RIG_KEYS)}")
            return
        for key in doc:
            if key not in _RIG_KEYS:
                self.problem("rig", f"{found}: unknown key {_show(key)}; accepted: {', '.join(_RIG_KEYS)}")
        out = {}
        for key in ("capture", "scene"):
            section = doc.get(key) or {}
            if not isinstance(section, dict):
                self.problem("rig", f"{found}: {key}: expected a mapping of options")
                continue
            out[key] = section
        common = {f.name for f in dataclasses.fields(SubjectOptions)}
        for key in out.get("scene", {}):
            if key not in common or key == "type":
                self.problem("rig", f"{found}: scene.{key}: a rig's scene: holds options every subject has "
                                    f"({', '.join(sorted(common - {'type'}))}); put a subject's own under "
                                    f"subjects: {{<type>: {{{key}: ...}}}}")
        subjects = doc.get("subjects") or {}
        if not isinstance(subjects, dict) or not all(isinstance(v, dict) for v in subjects.values()):
            self.problem("rig", f"{found}: subjects: expected a mapping of subject type to its options")
            subjects = {}
        self.rig_found = found
        out["subjects"] = subjects
        name = found.stem if found.parent == RIGS_DIR else str(found)
        self.rig_name, self.rig_path, self.rig_doc = name, where, out

    def preset(self, ref: Any, base: Path | None) -> tuple[dict, str] | None:
        """A scene file's options and the path it was read from; None (a problem) if it fails."""
        if not isinstance(ref, str) or not ref.strip():
            self.problem("scene.preset", f"{_show(ref)} is not accepted; expected the path of a scene file "
                                         f"(YAML), e.g. scenes/cuboid-paper.yaml")
            return None
        path = find_preset(ref, base)
        if path is None:
            shipped = sorted(p.stem for p in SCENES_DIR.glob("*.yaml")) if SCENES_DIR.is_dir() else []
            self.problem("scene.preset", f"{_show(ref)}: no such scene file (looked beside the sweep file, in the "
                                         f"current folder and in {SCENES_DIR}); shipped presets: "
                                         f"{', '.join(shipped) or 'none'}")
            return None
        try:
            doc = read_yaml_file(path, "a scene file")
        except ConfigError as exc:
            self.problems.extend(f"{self.source}: scene.preset: {m}" for m in exc.problems)
            return None
        if not isinstance(doc, dict) or not doc:
            self.problem("scene.preset", f"{path}: expected a mapping of a subject's options (type: ...)")
            return None
        if "preset" in doc:
            self.problem("scene.preset", f"{path}: a scene file cannot name another preset")
            return None
        return doc, str(path)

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
                params[key] = self.value(f"{path}.{key}", v, op.params[key])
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


def load_yaml(text: str, max_depth: int = MAX_DOCUMENT_DEPTH) -> Any:
    """Parse YAML text with :class:`StrictLoader`; raises ``yaml.YAMLError``, also for a
    document nested deeper than ``max_depth``. The depth is counted on PyYAML's event stream,
    which is read without recursion, before the (recursive) composer builds anything: a file
    of 5000 nested brackets is a message, not a RecursionError."""
    depth = 0
    for event in yaml.parse(text, Loader=StrictLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > max_depth:
                mark = event.start_mark
                raise yaml.YAMLError(f"nested deeper than {max_depth} levels (line {mark.line + 1}, column "
                                     f"{mark.column + 1}); no harness file nests that deep")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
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
    if isinstance(doc.get("scene"), str):  # a preset's path: overrides go beside it
        doc["scene"] = {"preset": doc["scene"]}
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


def read_yaml_file(path: Path, what: str = "a sweep file") -> Any:
    """A YAML file's document, read with every guard of a sweep file (size, encoding, strict
    safe loading, expanded size); ConfigError naming the file otherwise."""
    from .userfiles import read_bounded

    path = Path(path)
    try:
        if path.is_dir():
            raise ConfigError([f"{path}: is a folder; expected {what} (YAML)"])
        text = read_bounded(path, MAX_FILE_BYTES, what).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError([f"{path}: not UTF-8 text (byte {exc.start}); {what} is YAML"]) from None
    try:
        document = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError([f"{path}: not valid YAML: {' '.join(str(exc).split())}"]) from None
    check_size(document, str(path))
    return document


def find_path(ref: str, base: Path | None) -> Path:
    """A file or folder a scene names, absolute: beside the sweep or scene file (``base``), from
    the current folder, or from the project; where none exists, as if beside ``base`` (its
    subject then says it is missing)."""
    ref_path = Path(ref).expanduser()
    if ref_path.is_absolute():
        return ref_path
    candidates = ([Path(base) / ref_path] if base is not None else []) + [Path.cwd() / ref_path,
                                                                        SCENES_DIR.parent / ref_path]
    return next((c for c in candidates if c.exists()), candidates[0]).resolve()


def find_preset(ref: str, base: Path | None, shipped: Path = SCENES_DIR) -> Path | None:
    """The scene file ``ref`` names: a path beside the sweep file (``base``), from the current
    folder, from the project (``scenes/x.yaml``), or a shipped file's name in ``shipped``
    (``cuboid-paper``)."""
    ref_path = Path(ref).expanduser()
    if ref_path.is_absolute():
        candidates = [ref_path]
    else:
        candidates = [Path(base) / ref_path] if base is not None else []
        candidates += [Path.cwd() / ref_path, SCENES_DIR.parent / ref_path, shipped / ref_path,
                       shipped / f"{ref}.yaml"]
    # Anything there but a folder: a FIFO or a device is then refused by its reader, by name.
    return next((c for c in candidates if c.exists() and not c.is_dir()), None)


def load_sweep(path: str | Path, overrides: list[str] | None = None, limits: Limits | None = None) -> Sweep:
    """Read and validate a sweep file (with optional ``--set`` overrides, see
    :func:`apply_overrides`); raise :class:`ConfigError` listing every problem. A scene preset's
    relative path is looked up beside the sweep file first."""
    path = Path(path)
    document = read_yaml_file(path)
    if overrides:
        document = apply_overrides(document, overrides)
    return parse_sweep(document, source=str(path), limits=limits, base=path.parent)


def grid_size(axes: tuple[Axis, ...], groups: list[list[str]], n_seeds: int) -> int:
    """Cells the grid expands to, counted without expanding it (a zip group is one factor)."""
    grouped = {q: g[0] for g in groups for q in g}
    n = n_seeds
    for axis in axes:
        if grouped.get(axis.path, axis.path) == axis.path:
            n *= len(axis.values)
    return n


def parse_sweep(document: Any, source: str = "<sweep>", limits: Limits | None = None,
                base: Path | None = None) -> Sweep:
    """Validate a sweep document (already loaded from YAML) and expand its grid.

    Refuses, before expanding, a grid of more than ``limits.max_cells`` cells or an angle step
    of more than ``limits.max_views`` views. ``base`` is the folder a scene preset's relative
    path is looked up in first (the sweep file's). The returned sweep's ``document`` has the
    preset expanded, so it stands on its own.
    """
    limits = limits or Limits()
    p = _Parser(source, base)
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
    tree: dict[str, Any] = {}
    p.rig(document.get("rig"), base)
    raw_scene = document.get("scene")
    if isinstance(raw_scene, list) and raw_scene:
        tree["scene"], expanded = _scene_list(p, raw_scene, base)
    else:
        tree["scene"], expanded = p.scene(raw_scene, base)
    p.check_rig_subjects()
    raw_capture = document.get("capture")
    capture_origin = {}
    photographed = "type" in tree["scene"] and not get_subject(tree["scene"]["type"]).rendered
    if photographed and p.rig_name != "clean":
        p.problem("rig", f"{_show(document.get('rig'))}: photographs are not rendered, and a rig describes a "
                         f"rendered set-up (remove rig:)")
    elif p.rig_doc.get("capture") and isinstance(raw_capture, (dict, type(None))):
        capture_origin = {k: p.rig_path for k in p.rig_doc["capture"] if k not in (raw_capture or {})}
        raw_capture = {**p.rig_doc["capture"], **(raw_capture or {})}
        document = {**document, "capture": raw_capture}  # the saved sweep stands on its own
    for key, cls in _SECTION_CLASSES.items():
        raw = document.get(key)
        if key == "dense" and isinstance(raw, (bool, list)):  # ``dense: true`` (or a list: an axis)
            raw = {"enabled": raw}
        tree[key] = p.section(cls, raw, key, capture_origin if key == "capture" else None)
    _check_lens(p, raw_capture, capture_origin)
    tree["preprocess"] = p.preprocess(document.get("preprocess"))
    _check_reference(p, tree)
    _check_photographed(p, tree, document.get("capture"), document.get("reconstruction"))
    if "known" in _values(p, tree, "reconstruction.intrinsics", "estimate") and tree["scene"].get("truth") is None:
        p.problem("reconstruction.intrinsics", "'known' takes the cameras of the scene's truth model; a scene without "
                                               "truth: has none (use estimate)")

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

    tree["rig"] = p.rig_name
    cells = _expand(name, tree, tuple(p.axes), groups, seeds, p.scenes)
    dark = [c for c in cells if get_subject(c.config.scene.type).rendered
            and c.config.capture.lamp == 0 and c.config.capture.softboxes == 0]
    if dark:
        p.problem("capture.lamp", f"0 with softboxes 0 leaves the rig without light ({len(dark)} of {len(cells)} "
                                  f"cells, e.g. {dark[0].cell_id}); keep the lamp or add the soft boxes")
    for scene in dict.fromkeys(c.config.scene for c in cells):  # combinations only the subject knows
        cls = get_subject(scene.type)
        own = cls.check(scene)  # where targets sit is only asked of a subject that is whole
        for key, message in own + (_target_problems(cls, scene) if not own else []):
            p.problem(key, message)
    if p.problems:
        raise ConfigError(sorted(set(p.problems), key=p.problems.index))
    if expanded is not None and isinstance(document.get("scene"), (str, dict, list)):
        document = {**document, "scene": expanded}
    return Sweep(name=name, source=source, document=document, axes=tuple(p.axes),
                 seeds=tuple(seeds), cells=cells)


def scene_label(raw: Any, checked: dict) -> str:
    """A scene's name in a list of scenes: its preset's name, else its subject's type (a mesh's
    by its file's name)."""
    if isinstance(raw, dict) and isinstance(raw.get("label"), str):
        return raw["label"]
    ref = raw if isinstance(raw, str) else raw.get("preset") if isinstance(raw, dict) else None
    if isinstance(ref, str) and ref:
        return Path(ref).stem
    kind = str(checked.get("type", "scene"))
    for key in ("mesh", "images"):
        if checked.get(key):
            return f"{kind}-{Path(checked[key]).stem}"
    return kind.rsplit(".", 1)[-1].rsplit(":", 1)[-1]


#: What a scene's label may be: it names the scene in the table, the cell ids and the saved sweep.
LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,39}")


def safe_label(name: str) -> str:
    """A derived label (a mesh file's name, a preset's) within :data:`LABEL`: every run of other
    characters becomes one '-' (``mesh-Part 1 (v2)`` -> ``mesh-Part-1-v2``), so the saved sweep
    that names it parses again."""
    out = re.sub(r"[^A-Za-z0-9_.+-]+", "-", name).strip("-_.+")[:40].rstrip("-_.+")
    return out if LABEL.fullmatch(out) else "scene"


def _scene_list(p: _Parser, raw: list, base: Path | None) -> tuple[Any, list]:
    """``scene:`` as a list: one axis ``scene`` whose values are the scenes' labels, so one
    table holds the same grid on several subjects. A listed scene sweeps none of its options."""
    scenes, expanded, labels = {}, [], []
    for i, entry in enumerate(raw):
        n_axes, n_problems = len(p.axes), len(p.problems)
        given = entry.get("label") if isinstance(entry, dict) else None
        if isinstance(entry, dict) and "label" in entry:
            entry = {k: v for k, v in entry.items() if k != "label"}
        checked, merged = p.scene(entry, base)
        p.problems[n_problems:] = [m.replace(f"{p.source}: scene", f"{p.source}: scene[{i}]", 1)
                                   for m in p.problems[n_problems:]]
        if given is not None and not (isinstance(given, str) and LABEL.fullmatch(given)):
            p.problem(f"scene[{i}].label", f"{_show(given)} is not accepted; expected a name of up to 40 letters, "
                                           f"digits, '_', '.', '+', '-'")
            given = None
        if len(p.axes) > n_axes:
            swept = ", ".join(a.path for a in p.axes[n_axes:])
            del p.axes[n_axes:]
            p.problem(f"scene[{i}]", f"sweeps {swept}; a scene in a list of scenes cannot sweep its own options "
                                     f"(list one scene per value instead)")
        if checked.get("type") and not get_subject(checked["type"]).rendered:
            p.problem(f"scene[{i}]", "photographs cannot be one of a list of scenes; run them as a sweep of their own")
        label = given if isinstance(given, str) else safe_label(scene_label(entry, checked))
        if label in scenes:
            label = f"{label[:40 - len(str(i)) - 1]}-{i}"
        labels.append(label)
        scenes[label] = checked
        # The saved sweep names each scene as this one did, so its cells keep their ids.
        expanded.append({"label": label, **merged} if isinstance(merged, dict) else merged)
    p.axes.insert(0, Axis("scene", tuple(labels)))
    p.scenes = scenes
    return scenes[labels[0]], expanded


def _check_lens(p: _Parser, capture: Any, origin: dict[str, str]) -> None:
    """The lens is given one way: a field of view or a focal length, an aperture or an f-number
    (which needs the focal length)."""
    if not isinstance(capture, dict):
        return
    where = lambda key: f" (set in {origin[key]})" if key in origin else ""  # noqa: E731
    for old, new in _LENS_PAIRS:
        if old in capture and new in capture and capture[new] is not None:
            p.problem(f"capture.{old}", f"{_show(capture[old])}{where(old)} conflicts with {new} "
                                        f"{_show(capture[new])}{where(new)}, which sets it; give one of the two "
                                        f"({new}: null gives {old} back)")
    if capture.get("f_number") is not None and capture.get("focal_length_mm") is None:
        p.problem("capture.f_number", f"{_show(capture['f_number'])}{where('f_number')} needs the lens's "
                                      f"focal_length_mm (the aperture is focal length / f-number)")


def _check_photographed(p: _Parser, tree: dict, capture: Any, reconstruction: Any = None) -> None:
    """A subject that is photographed, not rendered: only ``capture.angle_step`` applies. For one
    revolution (the folder's ``angle_step``) it is a multiple of the folder's step and defaults
    to it; with ``angles`` it subsamples the ring when given; for a set as it comes it is refused
    and stands for the ring's mean step (360 / photographs). Without an order to rely on,
    matching is exhaustive unless the sweep names a matcher."""
    if "type" not in tree["scene"] or get_subject(tree["scene"]["type"]).rendered:
        return
    from .subjects.photos import CAPTURE_KEYS, step_problems

    for key in capture if isinstance(capture, dict) else ():
        if key not in CAPTURE_KEYS:
            p.problem(f"capture.{key}", f"photographs are not rendered; only {', '.join(CAPTURE_KEYS)} applies "
                                        f"to a {tree['scene']['type']} scene (remove {key})")
    folder_step = tree["scene"].get("angle_step")
    given = isinstance(capture, dict) and "angle_step" in capture
    if folder_step is None:
        from .subjects.photos import photo_files

        reconstruction = reconstruction if isinstance(reconstruction, dict) else {}
        if "matcher" not in reconstruction:  # no order to rely on: every pair
            tree["reconstruction"]["matcher"] = "exhaustive"
        if tree["scene"].get("angles"):
            tree["scene"]["subsample"] = given
        elif given:
            p.problem("capture.angle_step", "a folder without angle_step or angles is a set as it comes: every "
                                            "photograph is used; give scene.angles (a CSV of name,angle_deg) to "
                                            "take photographs at a step")
        images = tree["scene"].get("images")
        if not given and isinstance(images, str) and Path(images).is_dir():
            n = len(photo_files(Path(images)))
            if n:  # the row's angle_step: the ring's mean step (its n_views is then n)
                tree["capture"]["angle_step"] = 360.0 / n
            if n > 300 and tree["reconstruction"].get("matcher") == "exhaustive":
                logger.warning("%s: %d photographs matched exhaustively: %d pairs; a few hundred images take hours on "
                               "2 cores (matcher: sequential with angles is cheaper)", images, n, n * (n - 1) // 2)
        return
    if not isinstance(folder_step, float):
        return
    if "angle_step" not in tree["capture"]:
        tree["capture"]["angle_step"] = folder_step
    for message in step_problems(folder_step, _values(p, tree, "capture.angle_step", folder_step)):
        p.problem("capture.angle_step", message)


def _target_problems(cls, scene) -> list[tuple[str, str]]:
    """A scene's targets against its subject: where they are printed, and what a subject with
    no lengths of its own (or no ground truth) needs of them."""
    from .targets import check_for_rendering

    targets = scene.targets
    if targets is None and getattr(scene, "truth", None) is not None:
        return []  # measured against the calibrated cameras
    if targets is None:
        what = (f"a {cls.name} has no lengths of its own and is" if cls.rendered
                else "photographs have no lengths of their own and are (or against a truth: model)")
        return [] if cls.references else [("scene.targets", f"missing; {what} measured by the scale bars of "
                                                            f"targets (a targets file)")]
    if not cls.rendered:
        return [("scene.targets", f"bar {b.name}: no length_mm; on photographs every bar needs the calipers' "
                                  f"number") for b in targets.bars if b.length_mm is None]
    subject = cls(scene)
    return [("scene.targets", m) for m in check_for_rendering(targets, subject.flat_faces(),
                                                              subject.footprint_radius_mm(), "targets")]


def _check_reference(p: _Parser, tree: dict) -> None:
    """``measurement.reference`` must be one of the subject's reference lengths (of every
    subject, in a list of scenes)."""
    for scene in (p.scenes.values() if p.scenes else [tree["scene"]]):
        if "type" in scene:
            _check_reference_of(p, tree, get_subject(scene["type"]))


def _check_reference_of(p: _Parser, tree: dict, cls) -> None:
    for value in _values(p, tree, "measurement.reference", None):
        if value is not None and not cls.references:
            p.problem("measurement.reference", f"{_show(value)}: a {cls.name} has no lengths of its own; the "
                                               f"reference of its scale bars is the targets file's reference")
            continue
        if value is not None and value not in cls.references:
            p.problem("measurement.reference", f"{_show(value)} is not a reference length of the {cls.name}; "
                                               f"accepted: {', '.join(repr(r) for r in cls.references)}, or null "
                                               f"(the {cls.name}'s own: {cls.references[0]!r})")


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


def _build(name: str, tree: dict, seed: int, scenes: dict | None = None) -> CellConfig:
    scene = scenes[tree["scene"]] if isinstance(tree["scene"], str) else tree["scene"]
    rec = dict(tree["reconstruction"])
    for key in _PYCOLMAP_SECTIONS:
        rec[key] = tuple(sorted(rec.get(key, {}).items()))
    return CellConfig(
        name=name,
        scene=get_subject(scene["type"]).Options(**scene),
        capture=CaptureOptions(**tree["capture"]),
        preprocess=tuple(
            PreprocessStep(op=s["op"], params=tuple((k, v) for k, v in s.items() if k != "op"))
            for s in tree["preprocess"]
        ),
        reconstruction=ReconstructionOptions(**rec),
        measurement=MeasurementOptions(**tree["measurement"]),
        dense=DenseOptions(**tree["dense"]),
        seed=seed,
        rig=tree.get("rig", "clean"),
    )


def _expand(name: str, tree: dict, axes: tuple[Axis, ...], groups: list[list[str]],
            seeds: list[int], scenes: dict | None = None) -> tuple[Cell, ...]:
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
                          config=_build(name, concrete, seed, scenes)))
    return tuple(cells)
