"""The scene and rig sections of a sweep file and the files they name: scene presets, a
subject's own options, a list of scenes (one axis), the rig file, the targets file and the
truth model. :class:`SceneSections` is mixed into the sweep parser, whose ``problem``,
``value`` and ``section`` it uses.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from harness.errors import ConfigError
from harness.options import (
    Spec,
)
from harness.subjects import SubjectError, get_subject
from harness.subjects import accepted as accepted_subjects
from harness.subjects.base import SubjectOptions
from harness.sweep.grid import LABEL, Axis, safe_label
from harness.sweep.presets import RIGS_DIR, SCENES_DIR, find_path, find_preset, scene_label
from harness.userfiles import read_yaml_file, show_value

if TYPE_CHECKING:
    from harness.sweep.parser import _Parser

#: The keys a rig file may hold.
_RIG_KEYS = ("description", "capture", "scene", "subjects")


class SceneSections:
    """The scene: and rig: sections (see the module); the parser's state they set: ``rig_name``,
    ``rig_doc``, ``rig_path``, ``scenes``."""

    def check_rig_subjects(self) -> None:
        """A rig's ``subjects:`` key that names no rendered built-in and none of this sweep's
        subjects is a typo (``cubiod``) whose settings would silently not apply: refused."""
        from harness.subjects import BUILTIN

        accepted = [n for n in BUILTIN if get_subject(n).rendered] + sorted(self.subject_names - set(BUILTIN))
        for key in self.rig_doc.get("subjects", {}):
            if key not in accepted:
                self.problem("rig", f"{self.rig_found}: subjects.{key}: not a rendered subject's name; accepted: "
                                    f"{', '.join(accepted)}")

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


def scene_list(p: _Parser, raw: list, base: Path | None) -> tuple[Any, list]:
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
