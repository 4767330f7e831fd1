"""The sweep files' JSON Schema: generated from the option specs, shipped, and agreeing with the
parser on every shipped file and on malformed ones."""

from __future__ import annotations

import copy
from pathlib import Path

import jsonschema
import pytest
import yaml

from harness.errors import ConfigError
from harness.sweep.parser import parse_sweep
from harness.sweep.schema import preset_schema, rig_schema, schema_text, sweep_schema

ROOT = Path(__file__).resolve().parents[2]
SWEEP = jsonschema.Draft202012Validator(sweep_schema())


def _errors(validator, document) -> list[str]:
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message[:160]}" for e in validator.iter_errors(document)]


def test_the_schema_is_valid_json_schema_and_the_shipped_copy_is_current():
    jsonschema.Draft202012Validator.check_schema(sweep_schema())
    shipped = ROOT / "sweeps" / "sweep.schema.json"
    assert shipped.read_text() == schema_text(), "regenerate it: harness schema > sweeps/sweep.schema.json"


@pytest.mark.parametrize("path", sorted((ROOT / "sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_sweep_is_valid(path):
    assert _errors(SWEEP, yaml.safe_load(path.read_text())) == []


def test_every_shipped_rig_and_preset_is_valid():
    rigs, presets = jsonschema.Draft202012Validator(rig_schema()), jsonschema.Draft202012Validator(preset_schema())
    for path in sorted((ROOT / "rigs").glob("*.yaml")):
        assert _errors(rigs, yaml.safe_load(path.read_text())) == [], path.name
    for path in sorted((ROOT / "scenes").glob("*.yaml")):
        assert _errors(presets, yaml.safe_load(path.read_text())) == [], path.name


BASE = {"name": "t", "scene": {"type": "cuboid", "size_mm": [60, 40, 30]},
        "capture": {"angle_step": [15, 30], "resolution": [320, 240]},
        "preprocess": [{"op": "resize", "factor": 0.5}, {"op": "clahe", "clip_limit": [1.0, 2.0]}], "seeds": [0, 1]}

MALFORMED = {
    "an unknown top-level key": lambda d: d.update(sedes=[0]),
    "an unknown capture option": lambda d: d["capture"].update(angel_step=15),
    "an angle step out of range": lambda d: d["capture"].update(angle_step=[15, 200]),
    "a resolution of three numbers": lambda d: d["capture"].update(resolution=[320, 240, 3]),
    "an unknown operation": lambda d: d["preprocess"].append({"op": "sharpen_more"}),
    "an operation's unknown parameter": lambda d: d["preprocess"][1].update(clip=2.0),
    "a negative seed": lambda d: d.update(seeds=[-1]),
    "the dragonfly's option on the cuboid": lambda d: d["scene"].update(body_contrast=0.5),
    "a misspelt subject option": lambda d: d["scene"].update(size=[60, 40, 30]),
}


@pytest.mark.parametrize("why", list(MALFORMED))
def test_a_malformed_sweep_is_rejected_by_the_schema_and_by_the_parser(why):
    assert _errors(SWEEP, BASE) == [] and parse_sweep(copy.deepcopy(BASE)).cells  # the base is good
    bad = copy.deepcopy(BASE)
    MALFORMED[why](bad)
    assert _errors(SWEEP, bad), why
    with pytest.raises(ConfigError):
        parse_sweep(copy.deepcopy(bad))
