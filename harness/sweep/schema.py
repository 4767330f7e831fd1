"""A JSON Schema of sweep files, scene presets and rig files, generated from the option specs.

The option dataclasses (:mod:`harness.options`, each subject's options, the preprocessing
operations' parameters) are the single source of every key, type, range and default; this module
writes them as a JSON Schema (draft 2020-12) so that an editor with a YAML language server
completes and checks a sweep file as it is typed. The shipped copy is ``sweeps/sweep.schema.json``
(``harness schema`` prints it; a test keeps the two equal). The parser stays the judge: the schema
cannot say what only the parser checks across keys (lens pairs, a photographed scene's options, a
targets file's content, the grid's size), and says so in its descriptions.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from harness.options import (
    _PYCOLMAP_SECTIONS,
    MAX_SEED,
    SECTIONS,
    ReconstructionOptions,
    Spec,
)
from harness.pipeline.preprocess import OPS
from harness.subjects import BUILTIN, get_subject
from harness.sweep.grid import KEY_PATH, LABEL

SCHEMA_ID = "https://github.com/harness/photogrammetry-harness/sweep.schema.json"
_TYPES = {int: "integer", float: "number", str: "string", bool: "boolean"}


def spec_schema(spec: Spec) -> dict:
    """One value an option takes (not yet a list of values, an axis)."""
    scalar: dict[str, Any] = {"type": _TYPES[spec.kind]}
    if spec.choices is not None:
        scalar = {"enum": list(spec.choices)}
    if spec.lo is not None:
        scalar["exclusiveMinimum" if spec.lo_open else "minimum"] = spec.lo
    if spec.hi is not None:
        scalar["exclusiveMaximum" if spec.hi_open else "maximum"] = spec.hi
    value = scalar if spec.n is None else {"type": "array", "items": scalar, "minItems": spec.n, "maxItems": spec.n}
    value["description"] = spec.accepted()
    if spec.optional:
        value = {"anyOf": [value, {"type": "null"}], "description": value["description"]}
    return value


def sweepable(spec: Spec) -> dict:
    """An option's value, or (where the option may be swept) a list of values: a grid axis."""
    value = spec_schema(spec)
    if not spec.sweep:
        return value
    return {"anyOf": [value, {"type": "array", "items": value, "minItems": 1}],
            "description": value["description"] + "; a list of such values is a grid axis"}


def section_schema(cls: type) -> dict:
    """A section of option dataclass ``cls``: its keys, none other."""
    props: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if "spec" in f.metadata:
            props[f.name] = sweepable(f.metadata["spec"])
        elif cls is ReconstructionOptions and f.name in _PYCOLMAP_SECTIONS:
            props[f.name] = {"type": "object", "description": f"pycolmap's {_PYCOLMAP_SECTIONS[f.name]} options by "
                             f"name; their names and bounds are checked when the sweep is read"}
        elif f.metadata.get("targets"):
            props[f.name] = {"type": ["string", "object"], "description": "a targets file (its path) or its "
                             "content inline: dictionary, markers, bars, reference"}
        elif f.metadata.get("truth"):
            props[f.name] = {"type": ["string", "object"], "description": "the calibrated cameras: a COLMAP model "
                             "folder, or {model, units, cloud}"}
        elif f.metadata.get("spheres"):
            props[f.name] = {"type": "array", "description": "the spheres' centres and diameters"}
    return {"type": "object", "properties": props, "additionalProperties": False}


def subject_schema(name: str) -> dict:
    """A scene of the built-in subject ``name``: ``type`` and its own options."""
    schema = section_schema(get_subject(name).Options)
    schema["properties"] = {"type": {"const": name}, **{k: v for k, v in schema["properties"].items() if k != "type"}}
    schema["required"] = ["type"]
    return schema


def scene_schema() -> dict:
    """``scene:``: a preset's name or path, a built-in subject's options (or a preset with
    overrides), another subject by ``module:Class`` (its own options checked when read), or a
    list of labelled scenes."""
    one: dict[str, Any] = {"type": "object", "properties": {
        "type": {"type": "string", "description": f"the subject: {', '.join(list(BUILTIN))}, or your own as "
                 f"module:Class"},
        "preset": {"type": "string", "description": "a scene preset to start from (its keys may be overridden here)"},
        "label": {"type": "string", "pattern": f"^{LABEL.pattern}$", "description": "the scene's name in a list"}},
        "allOf": []}
    for name in list(BUILTIN):
        own = subject_schema(name)
        props = {**own["properties"], "preset": one["properties"]["preset"], "label": one["properties"]["label"]}
        one["allOf"].append({"if": {"properties": {"type": {"const": name}}, "required": ["type"]},
                             "then": {"properties": props, "additionalProperties": False}})
    preset = {"type": "string", "description": "a scene preset: a shipped one's name or a file"}
    return {"anyOf": [preset, one, {"type": "array", "items": {"anyOf": [preset, one]}, "minItems": 1,
                                    "description": "several scenes: one grid, a scene axis"}]}


def preprocess_schema() -> dict:
    """``preprocess:``: a list of operations, each ``op`` with its own parameters."""
    steps = []
    for name, op in sorted(OPS.items()):
        props: dict[str, Any] = {"op": {"const": name}}
        for key, param in op.params.items():
            props[key] = sweepable(param)
            if param.doc:
                props[key]["description"] = param.doc
        steps.append({"type": "object", "properties": props, "additionalProperties": False,
                      "required": ["op", *[k for k, p in op.params.items() if p.required]]})
    return {"type": "array", "items": {"oneOf": steps}, "description": "image operations, in order"}


def sweep_schema() -> dict:
    """The whole sweep file, with the scene and rig definitions it shares with presets and rigs."""
    defs = {"scene": scene_schema(), **{name: section_schema(cls) for name, cls in SECTIONS.items()},
            "preprocess": preprocess_schema()}
    dense = {"anyOf": [{"$ref": "#/$defs/dense"}, {"type": "boolean"},
                       {"type": "array", "items": {"type": "boolean"}}], "description": "the dense stage's options, "
             "or true / false (a list of them: an axis)"}
    seed = {"type": "integer", "minimum": 0, "maximum": MAX_SEED}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID,
        "title": "harness sweep file",
        "description": "A sweep: a scene, the capture, the preprocessing, the reconstruction and the seeds; any "
                       "option given as a list is a grid axis. Generated from harness's option specs (harness "
                       "schema); harness sweep --dry-run checks what a schema cannot.",
        "type": "object", "additionalProperties": False, "required": ["name", "scene"],
        "properties": {
            "name": {"type": "string", "pattern": "^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$"},
            "rig": {"type": ["string", "null"], "description": "a rig: clean (default), paper, or a rig file"},
            "scene": {"$ref": "#/$defs/scene"},
            "capture": {"$ref": "#/$defs/capture"},
            "preprocess": {"$ref": "#/$defs/preprocess"},
            "reconstruction": {"$ref": "#/$defs/reconstruction"},
            "dense": dense,
            "measurement": {"$ref": "#/$defs/measurement"},
            "seeds": {"anyOf": [seed, {"type": "array", "items": seed, "minItems": 1, "uniqueItems": True}]},
            "zip": {"type": "array", "items": {"type": "array", "items": {"type": "string",
                                                                           "pattern": f"^{KEY_PATH.pattern}$"}},
                    "description": "groups of swept key paths that vary together"},
            "trials": trials_schema(),
            "labels": {"type": "object", "propertyNames": {"pattern": f"^{KEY_PATH.pattern}$"},
                       "additionalProperties": {"type": "array", "items": {"type": "string", "minLength": 1,
                                                                           "maxLength": 40}},
                       "description": "a readable name per value of a swept key path (a zip group's first), "
                                      "for figures and tables"},
        },
        "$defs": defs,
    }


def trials_schema() -> dict:
    """``trials:``: what each seed draws besides the sensor, and the bounds (harness.sweep.trials)."""
    from harness.sweep.trials import BOUNDS, FACTORS

    return {"type": "object", "additionalProperties": False,
            "description": "independent trials: what each seed draws into its cells' options (default vary: [sensor])",
            "properties": {"vary": {"type": "array", "items": {"enum": list(FACTORS)}, "uniqueItems": True},
                           **{k: {"type": "number", "minimum": lo, "maximum": hi} for k, (lo, hi) in BOUNDS.items()}}}


def rig_schema() -> dict:
    """A rig file: its description, the capture options it sets, the scene options it sets and
    per-subject scene options."""
    base = sweep_schema()
    return {"$schema": base["$schema"], "title": "harness rig file", "type": "object", "additionalProperties": False,
            "properties": {"description": {"type": "string"}, "capture": {"$ref": "#/$defs/capture"},
                           "scene": {"type": "object"}, "subjects": {"type": "object"}},
            "$defs": base["$defs"]}


def preset_schema() -> dict:
    """A scene preset file: one scene (a subject's options with its type)."""
    base = sweep_schema()
    return {"$schema": base["$schema"], "title": "harness scene preset", "$ref": "#/$defs/scene",
            "$defs": base["$defs"]}


def schema_text() -> str:
    """The shipped ``sweeps/sweep.schema.json``: :func:`sweep_schema` as stable JSON."""
    return json.dumps(sweep_schema(), indent=1, sort_keys=True) + "\n"
