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

import dataclasses
import re
from pathlib import Path
from typing import Any

from harness.errors import ConfigError
from harness.options import (
    _PYCOLMAP_SECTIONS,
    MAX_SEED,
    CaptureOptions,
    DenseOptions,
    MeasurementOptions,
    ReconstructionOptions,
    Spec,
)
from harness.pipeline import preprocess as _preprocess
from harness.subjects import SubjectError, get_subject, other_subjects_with
from harness.subjects import accepted as accepted_subjects
from harness.subjects.base import SubjectOptions
from harness.sweep.checks import (
    PYCOLMAP_BOUNDS,
    check_lens,
    check_photographed,
    check_reference,
    check_work,
    pycolmap_rejects,
    target_problems,
)
from harness.sweep.grid import LABEL, Axis, Limits, Sweep, axis_values, expand_grid, grid_size, safe_label, zip_groups
from harness.sweep.overrides import apply_overrides
from harness.sweep.presets import RIGS_DIR, SCENES_DIR, find_path, find_preset, scene_label
from harness.userfiles import check_size, read_yaml_file, show_value

__all__ = ["ConfigError", "load_sweep", "parse_sweep", "Limits"]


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
        from harness.subjects import BUILTIN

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
                self.problem(path, f"{show_value(raw)} cannot be swept; expected {spec.accepted()}")
                return None
            if not raw:
                self.problem(path, "an empty list sweeps nothing; give at least one value")
                return None
            values = []
            for i, v in enumerate(raw):
                c, why = spec.coerce(v)
                if why:
                    self.problem(f"{path}[{i}]", f"{show_value(v)} is not accepted; {why}")
                values.append(c)
            if len(values) == 1:
                return values[0]
            self.axes.append(Axis(path, tuple(values)))
            return values[0]
        c, why = spec.coerce(raw)
        if why:
            self.problem(path, f"{show_value(raw)} is not accepted; {why}")
        return c

    def section(self, cls: type, raw: Any, path: str, origin: dict[str, str] | None = None,
                subject: str | None = None) -> dict:
        """Check a section's keys and values against option dataclass ``cls``. ``origin`` names
        the file a key came from (a scene preset); ``subject`` the scene's, for hints."""
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            self.problem(path, f"{show_value(raw)} is not accepted; expected a mapping of options")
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
                    f"unknown key {show_value(key)}{hint}; accepted: {', '.join(sorted(fields))}",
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
            self.problem("scene", f"{show_value(raw)} is not accepted; expected a mapping of a subject's options "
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
            self.problem("scene.type", f"{show_value(kind)} is not accepted; accepted: {accepted_subjects()}")
            return {}, merged
        if isinstance(kind, list):
            self.problem("scene.type", f"{show_value(kind)} cannot be swept; to run the grid on several "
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
            from harness.subjects.photos import RENDER_ONLY_SCENE_KEYS

            for key in RENDER_ONLY_SCENE_KEYS:
                if key in merged:
                    self.problem(f"scene.{key}", f"photographs are not rendered; {key} describes a render "
                                                 f"(remove it from a {cls.name} scene)")
        if out.get("targets") is not None:  # the saved sweep carries its targets inline
            from harness.options import to_jsonable

            merged["targets"] = to_jsonable(out["targets"])
        if out.get("truth") is not None:  # and its truth with absolute paths
            from harness.options import to_jsonable

            merged["truth"] = to_jsonable(out["truth"])
        return out, merged

    def spheres(self, path: str, raw: Any) -> tuple:
        """Calibrated spheres, each ``{centre_mm: [x, y, z], diameter_mm: d}``, as a tuple of
        ``(x, y, z, d)``; () (with the problems noted) when not valid."""
        if raw is None:
            return ()
        if not isinstance(raw, list):
            self.problem(path, f"{show_value(raw)} is not accepted; expected a list of spheres, each "
                               f"{{centre_mm: [x, y, z], diameter_mm: d}}")
            return ()
        out = []
        for i, s in enumerate(raw):
            where = f"{path}[{i}]"
            if not isinstance(s, dict) or set(s) != {"centre_mm", "diameter_mm"}:
                self.problem(where, f"{show_value(s)} is not accepted; expected {{centre_mm: [x, y, z], diameter_mm: d}}")
                continue
            centre, why = Spec(float, n=3, lo=-1000.0, hi=1000.0).coerce(s["centre_mm"])
            if why:
                self.problem(f"{where}.centre_mm", f"{show_value(s['centre_mm'])} is not accepted; {why}")
                continue
            d, why = Spec(float, lo=0.1, hi=1000.0).coerce(s["diameter_mm"])
            if why:
                self.problem(f"{where}.diameter_mm", f"{show_value(s['diameter_mm'])} is not accepted; {why}")
                continue
            out.append((*centre, d))
        return tuple(out)

    def truth(self, path: str, raw: Any, base: Path | None):
        """``{model: DIR, units: m | cm | mm, cloud: FILE}`` (or just the model's folder) as a
        :class:`~harness.subjects.photos.TruthSource` with absolute paths; None (with the
        problems noted) when it is not one. The model itself is read by the subject's check."""
        from harness.subjects.photos import TRUTH_KEYS, TruthSource
        from harness.truth.cameras import UNITS

        if raw is None:
            return None
        if isinstance(raw, str):
            raw = {"model": raw}
        if not isinstance(raw, dict):
            self.problem(path, f"{show_value(raw)} is not accepted; expected {{model: DIR, units: m, cloud: FILE}}")
            return None
        bad = False
        for key in raw:
            if key not in TRUTH_KEYS:
                self.problem(f"{path}.{key}", f"unknown key {show_value(key)}; accepted: {', '.join(TRUTH_KEYS)}")
                bad = True
        model, units, cloud = raw.get("model"), raw.get("units", "m"), raw.get("cloud", "")
        if not isinstance(model, str) or not model.strip():
            self.problem(f"{path}.model", f"{show_value(model)} is not accepted; expected the folder of a COLMAP model "
                                          f"of the true cameras")
            bad = True
        if units not in UNITS:
            self.problem(f"{path}.units", f"{show_value(units)} is not accepted; expected one of {', '.join(UNITS)}")
            bad = True
        if not isinstance(cloud, str):
            self.problem(f"{path}.cloud", f"{show_value(cloud)} is not accepted; expected the path of a PLY scan")
            bad = True
        if bad:
            return None
        return TruthSource(str(find_path(model, base)), units, str(find_path(cloud, base)) if cloud else "")

    def targets(self, path: str, raw: Any, base: Path | None):
        """A targets file by path (looked up like a preset, and in scenes/targets/) or inline;
        None (with the problems noted) when it is not valid."""
        from harness.targets.spec import load_targets, parse_targets

        if raw is None:
            return None
        try:
            if isinstance(raw, dict):
                return parse_targets(raw, f"{self.source}: {path}")
            if isinstance(raw, str) and raw.strip():
                found = find_preset(raw, base, SCENES_DIR / "targets")
                if found is None:
                    self.problem(path, f"{show_value(raw)}: no such targets file (looked beside the sweep file, in "
                                       f"the current folder and in {SCENES_DIR / 'targets'})")
                    return None
                return load_targets(found)
        except ConfigError as exc:
            self.problems.extend(m if m.startswith(self.source) else f"{self.source}: {path}: {m}"
                                 for m in exc.problems)
            return None
        self.problem(path, f"{show_value(raw)} is not accepted; expected the path of a targets file or its mapping "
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
            self.problem("rig", f"{show_value(ref)} is not accepted; expected a rig's name (clean, paper) or the path "
                                f"of a rig file{hint}")
            return
        if found is None:
            if ref is None:
                return  # no clean.yaml shipped: the defaults are the clean rig
            shipped = sorted(q.stem for q in RIGS_DIR.glob("*.yaml")) if RIGS_DIR.is_dir() else []
            self.problem("rig", f"{show_value(ref)}: no such rig (looked beside the sweep file, in the current folder "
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
                self.problem("rig", f"{found}: unknown key {show_value(key)}; accepted: {', '.join(_RIG_KEYS)}")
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
            self.problem("scene.preset", f"{show_value(ref)} is not accepted; expected the path of a scene file "
                                         f"(YAML), e.g. scenes/cuboid-paper.yaml")
            return None
        path = find_preset(ref, base)
        if path is None:
            shipped = sorted(p.stem for p in SCENES_DIR.glob("*.yaml")) if SCENES_DIR.is_dir() else []
            self.problem("scene.preset", f"{show_value(ref)}: no such scene file (looked beside the sweep file, in the "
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
            self.problem(path, f"{show_value(raw)} is not accepted; expected a mapping of {class_name} options")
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
            checked = self.value(f"{path}.{key}", v, PYCOLMAP_BOUNDS.get((class_name, key), Spec(kind)))
            swept = self.axes[-1].values if len(self.axes) > n_axes else (checked,)
            for value in swept:
                why = None if value is None else pycolmap_rejects(class_name, key, value)
                if why:
                    self.problem(f"{path}.{key}", f"{show_value(value)} rejected by pycolmap: {why}")
            out[key] = checked
        return out

    def preprocess(self, raw: Any) -> list[dict]:
        if raw is None:
            return []
        if not isinstance(raw, list):
            self.problem("preprocess", f"{show_value(raw)} is not accepted; expected a list of operations")
            return []
        steps = []
        for i, item in enumerate(raw):
            path = f"preprocess[{i}]"
            if not isinstance(item, dict) or "op" not in item:
                self.problem(path, f"{show_value(item)} is not accepted; expected a mapping with an 'op' key")
                continue
            name = item["op"]
            op = _preprocess.OPS.get(name) if isinstance(name, str) else None
            if op is None:
                self.problem(
                    f"{path}.op",
                    f"unknown operation {show_value(name)}; accepted: {', '.join(sorted(_preprocess.OPS))}",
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


def load_sweep(path: str | Path, overrides: list[str] | None = None, limits: Limits | None = None) -> Sweep:
    """Read and validate a sweep file (with optional ``--set`` overrides, see
    :func:`apply_overrides`); raise :class:`ConfigError` listing every problem. A scene preset's
    relative path is looked up beside the sweep file first."""
    path = Path(path)
    document = read_yaml_file(path)
    if overrides:
        document = apply_overrides(document, overrides)
    return parse_sweep(document, source=str(path), limits=limits, base=path.parent)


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
            p.problem(str(key), f"unknown key {show_value(key)}; accepted: {', '.join(_TOP_KEYS)}")
    name = document.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", name or ""):
        p.problem("name", f"{show_value(name)} is not accepted; expected a name of up to 100 letters, digits, "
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
        p.problem("rig", f"{show_value(document.get('rig'))}: photographs are not rendered, and a rig describes a "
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
    check_lens(p, raw_capture, capture_origin)
    tree["preprocess"] = p.preprocess(document.get("preprocess"))
    check_reference(p, tree)
    check_photographed(p, tree, document.get("capture"), document.get("reconstruction"))
    if "known" in axis_values(p, tree, "reconstruction.intrinsics", "estimate") and tree["scene"].get("truth") is None:
        p.problem("reconstruction.intrinsics", "'known' takes the cameras of the scene's truth model; a scene without "
                                               "truth: has none (use estimate)")

    seeds_raw = document.get("seeds", [0])
    if isinstance(seeds_raw, int) and not isinstance(seeds_raw, bool):
        seeds_raw = [seeds_raw]
    seeds: list[int] = []
    if not isinstance(seeds_raw, list) or not seeds_raw:
        p.problem("seeds", f"{show_value(seeds_raw)} is not accepted; expected a non-empty list of integers "
                           f"in [0, {MAX_SEED}]")
    else:
        for i, s in enumerate(seeds_raw):
            c, why = Spec(int, lo=0, hi=MAX_SEED).coerce(s)
            if why:
                p.problem(f"seeds[{i}]", f"{show_value(s)} is not accepted; {why}")
            else:
                seeds.append(c)
        if len(set(seeds)) != len(seeds):
            p.problem("seeds", f"{show_value(seeds_raw)} repeats a seed; each seed must be distinct")

    groups = zip_groups(p, document.get("zip"))
    check_work(p, tree, limits)
    if p.problems:
        raise ConfigError(p.problems)
    n_cells = grid_size(tuple(p.axes), groups, len(seeds))
    if n_cells > limits.max_cells:
        sizes = " x ".join(f"{len(a.values)} ({a.path})" for a in p.axes) or "1"
        raise ConfigError([f"{source}: the grid has {n_cells} cells ({sizes} x {len(seeds)} seeds), over the "
                           f"limit of {limits.max_cells}; make it smaller, zip axes that vary together, or "
                           f"raise the limit with --max-cells {n_cells}"])

    tree["rig"] = p.rig_name
    cells = expand_grid(name, tree, tuple(p.axes), groups, seeds, p.scenes)
    dark = [c for c in cells if get_subject(c.config.scene.type).rendered
            and c.config.capture.lamp == 0 and c.config.capture.softboxes == 0]
    if dark:
        p.problem("capture.lamp", f"0 with softboxes 0 leaves the rig without light ({len(dark)} of {len(cells)} "
                                  f"cells, e.g. {dark[0].cell_id}); keep the lamp or add the soft boxes")
    for scene in dict.fromkeys(c.config.scene for c in cells):  # combinations only the subject knows
        cls = get_subject(scene.type)
        own = cls.check(scene)  # where targets sit is only asked of a subject that is whole
        for key, message in own + (target_problems(cls, scene) if not own else []):
            p.problem(key, message)
    if p.problems:
        raise ConfigError(sorted(set(p.problems), key=p.problems.index))
    if expanded is not None and isinstance(document.get("scene"), (str, dict, list)):
        document = {**document, "scene": expanded}
    return Sweep(name=name, source=source, document=document, axes=tuple(p.axes),
                 seeds=tuple(seeds), cells=cells)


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
            p.problem(f"scene[{i}].label", f"{show_value(given)} is not accepted; expected a name of up to 40 letters, "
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
