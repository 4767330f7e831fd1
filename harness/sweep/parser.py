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
    SECTIONS,
    ReconstructionOptions,
    Spec,
)
from harness.pipeline import preprocess as _preprocess
from harness.shipped import sweep_file
from harness.subjects import get_subject, other_subjects_with
from harness.sweep.checks import (
    PYCOLMAP_BOUNDS,
    check_lens,
    check_photographed,
    check_reference,
    check_work,
    pycolmap_rejects,
    target_problems,
)
from harness.sweep.grid import Axis, Limits, Sweep, axis_labels, axis_values, expand_grid, grid_size, zip_groups
from harness.sweep.overrides import apply_overrides
from harness.sweep.scenes import SceneSections, scene_list
from harness.sweep.trials import parse_trials
from harness.userfiles import check_size, read_yaml_file, show_value

__all__ = ["ConfigError", "load_sweep", "parse_sweep", "Limits"]


# --------------------------------------------------------------------------------------------
# Parsing


_TOP_KEYS = ("name", "rig", "scene", "capture", "preprocess", "reconstruction", "dense", "measurement", "seeds", "zip",
             "labels", "trials")
#: What a rig file holds (see :meth:`_Parser.rig`).


class _Parser(SceneSections):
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
    path = sweep_file(path)  # a path, or a shipped sweep's name (quick)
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
    name = _check_top(p, document)
    tree: dict[str, Any] = {}
    p.rig(document.get("rig"), base)
    raw_scene = document.get("scene")
    if isinstance(raw_scene, list) and raw_scene:
        tree["scene"], expanded = scene_list(p, raw_scene, base)
    else:
        tree["scene"], expanded = p.scene(raw_scene, base)
    p.check_rig_subjects()
    document, raw_capture, capture_origin = _rig_capture(p, document, tree["scene"])
    for key, cls in SECTIONS.items():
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

    seeds = _seeds(p, document.get("seeds", [0]))
    trials = parse_trials(document.get("trials"), p.problem)
    groups = zip_groups(p, document.get("zip"))
    axis_labels(p, document.get("labels"), groups)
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
    cells = _expand(p, name, tree, groups, seeds, trials)
    if p.problems:
        raise ConfigError(sorted(set(p.problems), key=p.problems.index))
    if expanded is not None and isinstance(document.get("scene"), (str, dict, list)):
        document = {**document, "scene": expanded}
    return Sweep(name=name, source=source, document=document, axes=tuple(p.axes),
                 seeds=tuple(seeds), cells=cells)


def _expand(p: _Parser, name: str, tree: dict, groups, seeds, trials) -> tuple:
    """The grid's cells, each seed's trial drawn in (harness.sweep.trials), and their checks."""
    cells = expand_grid(name, tree, tuple(p.axes), groups, seeds, p.scenes, trials)
    _check_cells(p, cells)
    if set(trials.vary) - {"sensor"} and any(c.config.scene.type == "photos" for c in cells):
        p.problem("trials.vary", "photographs were taken once: their trials vary only what comes after the camera "
                                 "(RANSAC); placement, start_angle, lights and texture need a rendered scene")
    return cells


def _check_top(p: _Parser, document: dict) -> Any:
    """Unknown top-level keys and the sweep's name (returned as given)."""
    for key in document:
        if key not in _TOP_KEYS:
            p.problem(str(key), f"unknown key {show_value(key)}; accepted: {', '.join(_TOP_KEYS)}")
    name = document.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", name or ""):
        p.problem("name", f"{show_value(name)} is not accepted; expected a name of up to 100 letters, digits, "
                          f"'_', '.', '-'")
    return name


def _rig_capture(p: _Parser, document: dict, scene: dict) -> tuple[dict, Any, dict]:
    """The capture section with the rig's capture options under it: the document (with the merged
    section, so the saved sweep stands on its own), the raw section, and which keys came from the
    rig file. Photographs take no rig."""
    raw_capture = document.get("capture")
    capture_origin: dict[str, str] = {}
    photographed = "type" in scene and not get_subject(scene["type"]).rendered
    if photographed and p.rig_name != "clean":
        p.problem("rig", f"{show_value(document.get('rig'))}: photographs are not rendered, and a rig describes a "
                         f"rendered set-up (remove rig:)")
    elif p.rig_doc.get("capture") and isinstance(raw_capture, (dict, type(None))):
        capture_origin = {k: p.rig_path for k in p.rig_doc["capture"] if k not in (raw_capture or {})}
        raw_capture = {**p.rig_doc["capture"], **(raw_capture or {})}
        document = {**document, "capture": raw_capture}
    return document, raw_capture, capture_origin


def _seeds(p: _Parser, raw: Any) -> list[int]:
    """``seeds:``, an integer or a non-empty list of distinct ones in [0, MAX_SEED]."""
    if isinstance(raw, int) and not isinstance(raw, bool):
        raw = [raw]
    seeds: list[int] = []
    if not isinstance(raw, list) or not raw:
        p.problem("seeds", f"{show_value(raw)} is not accepted; expected a non-empty list of integers "
                           f"in [0, {MAX_SEED}]")
        return seeds
    for i, s in enumerate(raw):
        c, why = Spec(int, lo=0, hi=MAX_SEED).coerce(s)
        if why:
            p.problem(f"seeds[{i}]", f"{show_value(s)} is not accepted; {why}")
        else:
            seeds.append(c)
    if len(set(seeds)) != len(seeds):
        p.problem("seeds", f"{show_value(raw)} repeats a seed; each seed must be distinct")
    return seeds


def _check_cells(p: _Parser, cells: list) -> None:
    """What only the expanded cells show: a rig left without light, and the combinations of
    options only the subject knows (where its targets sit is only asked of a whole subject)."""
    dark = [c for c in cells if get_subject(c.config.scene.type).rendered
            and c.config.capture.lamp == 0 and c.config.capture.softboxes == 0]
    if dark:
        p.problem("capture.lamp", f"0 with softboxes 0 leaves the rig without light ({len(dark)} of {len(cells)} "
                                  f"cells, e.g. {dark[0].cell_id}); keep the lamp or add the soft boxes")
    for scene in dict.fromkeys(c.config.scene for c in cells):
        cls = get_subject(scene.type)
        own = cls.check(scene)
        for key, message in own + (target_problems(cls, scene) if not own else []):
            p.problem(key, message)
