"""A sweep's grid: its axes, cells and seeds, the zip groups that vary together, and the
grid.json written beside a results table (what `analyze` reads instead of the sweep file).
"""

from __future__ import annotations

import copy
import functools
import itertools
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from harness.errors import ConfigError
from harness.options import (
    _PYCOLMAP_SECTIONS,
    CaptureOptions,
    CellConfig,
    DenseOptions,
    MeasurementOptions,
    PreprocessStep,
    ReconstructionOptions,
    config_hash,
)
from harness.subjects import get_subject
from harness.userfiles import show_value

if TYPE_CHECKING:
    from harness.sweep.parser import _Parser


#: Pixels of one view: 8192 x 8192 is already 0.8 GB of ground-truth positions.
MAX_PIXELS = 8192 * 8192


@dataclass(frozen=True)
class Limits:
    """How large a sweep may be before anything is expanded; raise with --max-cells, --max-views."""

    #: Cells of the grid, seeds included.
    max_cells: int = 10_000
    #: Views of one revolution: 720 is a 0.5-degree step.
    max_views: int = 720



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

    @functools.cached_property  # its hash reads the files a scene names (their digests are cached too)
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
                    tuple(tuple(g) for g in (self.document.get("zip") or [])),
                    tuple((k, tuple(v)) for k, v in (self.document.get("labels") or {}).items()))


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
    #: Readable names of an axis's values, one per value (a zip group's on its first key path):
    #: ``(path, (label, ...))`` pairs.
    labels: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def to_json(self) -> dict:
        from harness.options import to_jsonable

        return {"name": self.name, "seeds": list(self.seeds), "zip": [list(g) for g in self.zip],
                "axes": [{"path": a.path, "values": to_jsonable(list(a.values))} for a in self.axes],
                "labels": {k: list(v) for k, v in self.labels}}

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
        labels = data.get("labels", {})
        if not isinstance(labels, dict) or not all(
                KEY_PATH.fullmatch(k) and isinstance(v, list) and all(isinstance(x, str) and VALUE_LABEL.fullmatch(x)
                                                                      for x in v) for k, v in labels.items()):
            raise bad("labels are not key paths with lists of names")

        def frozen(v):
            return tuple(frozen(x) for x in v) if isinstance(v, list) else v

        return cls(name, tuple(seeds), tuple(Axis(a["path"], tuple(frozen(v) for v in a["values"])) for a in axes),
                   tuple(tuple(g) for g in groups), tuple((k, tuple(v)) for k, v in labels.items()))


def grid_size(axes: tuple[Axis, ...], groups: list[list[str]], n_seeds: int) -> int:
    """Cells the grid expands to, counted without expanding it (a zip group is one factor)."""
    grouped = {q: g[0] for g in groups for q in g}
    n = n_seeds
    for axis in axes:
        if grouped.get(axis.path, axis.path) == axis.path:
            n *= len(axis.values)
    return n


#: What a scene's label may be: it names the scene in the table, the cell ids and the saved sweep.
LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,39}")


def safe_label(name: str) -> str:
    """A derived label (a mesh file's name, a preset's) within :data:`LABEL`: every run of other
    characters becomes one '-' (``mesh-Part 1 (v2)`` -> ``mesh-Part-1-v2``), so the saved sweep
    that names it parses again."""
    out = re.sub(r"[^A-Za-z0-9_.+-]+", "-", name).strip("-_.+")[:40].rstrip("-_.+")
    return out if LABEL.fullmatch(out) else "scene"


def axis_values(p: _Parser, tree: dict, path: str, default: Any) -> list:
    """Every value the option at ``path`` takes in the grid (its axis, or its one value)."""
    for axis in p.axes:
        if axis.path == path:
            return list(axis.values)
    section, key = path.split(".")
    value = tree.get(section, {}).get(key, default)
    return [default if value is None else value]


def zip_groups(p: _Parser, raw: Any) -> list[list[str]]:
    if raw is None:
        return []
    if not isinstance(raw, list) or not all(isinstance(g, list) for g in raw):
        p.problem("zip", f"{show_value(raw)} is not accepted; expected a list of lists of key paths")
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


#: A value's readable name (``labels:``): printable, one line, at most 40 characters.
VALUE_LABEL = re.compile(r"[^\x00-\x1f\x7f|`<>\\]{1,40}")


def axis_labels(p: _Parser, raw: Any, groups: list[list[str]]) -> dict[str, list[str]]:
    """``labels:``: a readable name per value of an axis (a zip group's on its first key path),
    for tick labels and tables (``{"preprocess[0].kernel": [none, sharpen, all filters]}``)."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        p.problem("labels", f"{show_value(raw)} is not accepted; expected a mapping of swept key paths to lists of names")
        return {}
    by_path = {a.path: a for a in p.axes}
    later = {q for g in groups for q in g[1:]}
    out = {}
    for path, names in raw.items():
        where = f"labels.{path}"
        if path not in by_path or path in later:
            first = ", ".join(g[0] for g in groups) or "none"
            p.problem(where, f"{path!r} is not a swept key path (or not the first of its zip group: {first})")
        elif not isinstance(names, list) or len(names) != len(by_path[path].values):
            p.problem(where, f"expected a list of {len(by_path[path].values)} names, one per value")
        elif not all(isinstance(n, str) and VALUE_LABEL.fullmatch(n) for n in names) or len(set(names)) != len(names):
            p.problem(where, "names must be distinct text of 1-40 characters without | ` < > \\ or control characters")
        else:
            out[path] = list(names)
    return out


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


def expand_grid(name: str, tree: dict, axes: tuple[Axis, ...], groups: list[list[str]],
            seeds: list[int], scenes: dict | None = None, trials=None) -> tuple[Cell, ...]:
    """The grid's cells, seeds varying fastest; ``trials`` (a TrialSpec): what each seed draws
    into its cell's options besides the sensor (harness.sweep.trials)."""
    from harness.sweep.trials import TrialSpec, apply

    trials = trials or TrialSpec()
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
                          config=apply(_build(name, concrete, seed, scenes), trials)))
    return tuple(cells)
