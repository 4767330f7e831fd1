"""The results table and the plan of a sweep: the columns a cell's row starts with, the table
written atomically in cell order, the work a sweep implies before any is done, and the guard
that keeps one results folder to one configuration of one sweep."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pandas as pd

from harness.errors import ConfigError, FailureKind, Status
from harness.options import config_hash, to_jsonable
from harness.pipeline.preprocess import describe_steps
from harness.render.capture import capture_key, is_rendered, preprocess_key, render_key, view_angles
from harness.store.layout import Layout, atomic_write_text, json_safe, write_csv
from harness.sweep.grid import Cell, Sweep

#: The table's leading columns, in order; the rest follow in the order cells produced them.
FIRST_COLUMNS = ["cell_id", "seed", "status", "failure_stage", "failure_kind", "failure_reason", "angle_step",
                 "n_views", "registered", "mean_abs_pct_error"]


def axis_column(path: str) -> str:
    """Column name of a swept key path: ``preprocess[1].clip_limit`` -> ``preprocess_1_clip_limit``."""
    return path.replace("[", "_").replace("]", "").replace(".", "_")


def base_row(cell: Cell) -> dict:
    """The identifying columns of a cell's row, before any stage ran."""
    c = cell.config
    row: dict = {"cell_id": cell.cell_id, "config_hash": config_hash(c), "seed": c.seed}
    for path, value in cell.axis_values:
        row[axis_column(path)] = list(value) if isinstance(value, tuple) else value
    row.update({"rig": c.rig, "angle_step": c.capture.angle_step, "n_views": c.capture.n_views,
                "preprocess": describe_steps(c.preprocess), "matcher": c.reconstruction.matcher,
                "num_threads": c.reconstruction.num_threads,
                "status": Status.OK, "failure_stage": "", "failure_reason": "", "failure_kind": FailureKind.NONE})
    if c.trials:  # what the seed drew (harness.sweep.trials), beside the seed
        cap = c.capture
        row.update({"trial_vary": " ".join(c.trials), "trial_placement_x_mm": cap.placement_mm[0],
                    "trial_placement_y_mm": cap.placement_mm[1], "trial_yaw_deg": cap.yaw_deg,
                    "trial_start_angle_deg": cap.start_angle_deg, "trial_lamp": cap.lamp,
                    "trial_softboxes": cap.softboxes, "trial_softbox_balance": cap.softbox_balance,
                    "trial_texture_seed": getattr(c.scene, "texture_seed", None),
                    "trial_sensor_seed": c.seed if cap.sensor_seed < 0 else cap.sensor_seed})
    return row


def clean_row(row: dict) -> dict:
    """JSON-safe copy: NaN becomes null, numpy scalars plain numbers."""
    return json_safe(row)


def write_table(rows: list[dict], layout: Layout) -> None:
    df = pd.DataFrame([clean_row(r) for r in rows])
    cols = [c for c in FIRST_COLUMNS if c in df.columns] + [c for c in df.columns if c not in FIRST_COLUMNS]
    write_csv(layout.table, df[cols])


@dataclass(frozen=True)
class Plan:
    """The work a sweep implies, before any is done."""

    cells: int
    renders: int  # distinct (scene, optics, angle) Mitsuba renders
    captures: int
    preprocessed: int
    reconstructions: int


def plan(sweep: Sweep) -> Plan:
    renders = set()
    for c in sweep.cells:
        if not is_rendered(c.config.scene):
            continue
        key = render_key(c.config.scene, c.config.capture)
        renders.update((key, a) for a in view_angles(c.config.capture))
    captures = {capture_key(c.config.scene, c.config.capture, c.config.seed) for c in sweep.cells}
    pre = {preprocess_key(c.config) for c in sweep.cells}
    return Plan(len(sweep.cells), len(renders), len(captures), len(pre), len(sweep.cells))


def prepare(sweep: Sweep, layout: Layout, overwrite: bool) -> None:
    """Refuse a results folder holding another configuration of this sweep (unless
    ``overwrite``); save the sweep (presets expanded) and every cell's resolved configuration."""
    resolved = {"name": sweep.name, "cells": [
        {"cell_id": c.cell_id, "config": to_jsonable(c.config)} for c in sweep.cells]}
    text = json.dumps(resolved, indent=1, sort_keys=True)
    if layout.resolved.exists() and layout.resolved.read_text() != text and not overwrite:
        raise ConfigError([f"{layout.results}: holds results of a different configuration of "
                           f"this sweep; use --overwrite to replace them, or --out elsewhere"])
    layout.results.mkdir(parents=True, exist_ok=True)
    atomic_write_text(layout.resolved, text)
    atomic_write_text(layout.grid, json.dumps(sweep.grid.to_json(), indent=1, sort_keys=True, allow_nan=False) + "\n")
    import yaml

    atomic_write_text(layout.sweep_file, yaml.safe_dump(sweep.document, sort_keys=False))
