"""Running a sweep: every cell through capture, preprocessing, reconstruction, statistics and
measurement, one row per cell and seed in ``results.csv``.

Failure is data: a cell that fails records its stage and reason and the sweep goes on. A cell
whose ``record.json`` exists for the same configuration hash is not run again, so an
interrupted sweep resumes where it stopped; the table is rewritten atomically after each cell.
"""

from __future__ import annotations

import json
import math
import platform
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__, logger
from .capture import capture_key, make_capture, render_key, view_angles
from .config import Cell, ConfigError, Sweep, config_hash, stable_hash, to_jsonable
from .errors import CacheCorrupt, EnvironmentFault, is_environment_error
from .layout import Layout, atomic_write_text
from .measure import Truth, measure_reconstruction
from .preprocess import describe_steps, preprocess_folder
from .reconstruct import StageError
from .reconstruct import main as reconstruct
from .stats import database_statistics, model_statistics


def _versions() -> dict:
    import mitsuba
    import pycolmap

    from .variant import choose_variant

    return {"harness_version": __version__, "pycolmap_version": pycolmap.__version__,
            "mitsuba_version": mitsuba.__version__, "mitsuba_variant": choose_variant(),
            "python_version": platform.python_version()}


#: Written into a cell folder beside its model: which render folder the model was made from,
#: so ``harness measure`` can refuse to measure it against another scene.
PROVENANCE = "provenance.json"


def axis_column(path: str) -> str:
    """Column name of a swept key path: ``preprocess[1].clip_limit`` -> ``preprocess_1_clip_limit``."""
    return path.replace("[", "_").replace("]", "").replace(".", "_")


def preprocess_key(cell: Cell) -> str:
    c = cell.config
    return stable_hash({"capture": capture_key(c.scene, c.capture, c.seed), "steps": c.preprocess})


def base_row(cell: Cell) -> dict:
    """The identifying columns of a cell's row, before any stage ran."""
    c = cell.config
    row: dict = {"cell_id": cell.cell_id, "config_hash": config_hash(c), "seed": c.seed}
    for path, value in cell.axis_values:
        row[axis_column(path)] = list(value) if isinstance(value, tuple) else value
    row.update({"angle_step": c.capture.angle_step, "n_views": c.capture.n_views,
                "preprocess": describe_steps(c.preprocess), "matcher": c.reconstruction.matcher,
                "num_threads": c.reconstruction.num_threads,
                "status": "ok", "failure_stage": "", "failure_reason": "", "failure_kind": ""})
    return row


#: Keys a record must have to be taken as a cell's finished outcome.
RECORD_KEYS = ("cell_id", "config_hash", "seed", "status", "failure_stage", "failure_reason")
#: How often a cell whose cached inputs were found damaged is rerun after healing them.
MAX_HEALS = 2


def saved_record(cell: Cell, layout: Layout) -> dict | None:
    """The cell's record when it exists, is whole and is for the same configuration, else None
    (a damaged or foreign record is set aside with a warning and the cell runs again)."""
    from .integrity import read_sealed_json

    record = layout.cell_dir(cell.cell_id) / "record.json"
    try:
        saved = read_sealed_json(record)
    except FileNotFoundError:
        return None
    except (CacheCorrupt, OSError) as exc:
        logger.warning("cell %s: its record is damaged and the cell will run again (%s)", cell.cell_id, exc)
        return None
    if any(k not in saved for k in RECORD_KEYS) or saved.get("status") not in ("ok", "failed"):
        logger.warning("cell %s: its record lacks %s; the cell will run again", cell.cell_id,
                       ", ".join(k for k in RECORD_KEYS if k not in saved) or "a valid status")
        return None
    return saved if saved.get("config_hash") == config_hash(cell.config) else None


def write_record(cell: Cell, layout: Layout, row: dict) -> dict:
    from .integrity import write_sealed_json

    # Key order is kept (not sorted) so a resumed sweep writes the table with the same columns.
    row = _clean(row)
    write_sealed_json(layout.cell_dir(cell.cell_id) / "record.json", row)
    return row


def _preprocess(cell: Cell, layout: Layout, capture_dir: Path) -> Path:
    """The cell's preprocessed image set, made (or remade, when damaged) under its lock."""
    from .cache import ensure_folder
    from .integrity import write_manifest

    key = preprocess_key(cell)
    pre = layout.preprocessed_dir(key)

    def build():
        preprocess_folder(capture_dir / "images", pre / "images", cell.config.preprocess)
        write_manifest(pre, {"preprocess_key": key})

    ensure_folder(layout.cache, "preprocessed", key, pre, build)
    return pre


def run_cell(cell: Cell, layout: Layout, cache: bool = True) -> dict:
    """Run one cell end to end, write its ``record.json`` and return its row.

    Never raises for a scientific failure: that is a row with status ``failed``. A damaged
    cache entry is recomputed and the cell rerun; a fault of the machine (disk full, a refused
    permission, an entry that stays damaged) raises :class:`EnvironmentFault` and records
    nothing, so the next run retries the cell. Holds the cell folder's lock, so two processes
    never work on one cell; a cell another process finished meanwhile is returned as recorded.
    ``cache=False`` recomputes features and matches.
    """
    from .cache import StageCache, lock

    cell_dir = layout.cell_dir(cell.cell_id)
    cell_dir.mkdir(parents=True, exist_ok=True)
    with lock(cell_dir / ".lock"):
        done = saved_record(cell, layout)
        if done is not None:
            return done
        for attempt in range(MAX_HEALS + 1):
            try:
                row = _run_stages(cell, layout, StageCache(layout.cache) if cache else None)
                break
            except CacheCorrupt as exc:
                if attempt == MAX_HEALS:
                    raise EnvironmentFault(f"cell {cell.cell_id}: a cache entry is still damaged after being "
                                           f"recomputed {MAX_HEALS} times ({exc}); is the disk failing?") from exc
                logger.warning("cell %s: damaged input, recomputed and rerun: %s", cell.cell_id, exc)
        try:
            return write_record(cell, layout, row)
        except OSError as exc:
            raise EnvironmentFault(f"cell {cell.cell_id}: cannot write its record: {exc}") from exc


def _damaged(*folders: Path | None) -> list[str]:
    from .integrity import verify_manifest

    return [p for f in folders if f is not None for p in verify_manifest(f)]


def _check_inputs(*folders: Path | None) -> None:
    """Raise CacheCorrupt for the first of ``folders`` that no longer matches its manifest."""
    for folder in folders:
        problems = _damaged(folder) if folder is not None else []
        if problems:
            raise CacheCorrupt(folder, "; ".join(problems[:3]))


def _run_stages(cell: Cell, layout: Layout, cache) -> dict:
    c = cell.config
    cell_dir = layout.cell_dir(cell.cell_id)
    row = base_row(cell)
    stage = "capture"
    t_cell = time.perf_counter()
    cap_dir = pre = None
    try:
        t0 = time.perf_counter()
        cap = make_capture(layout, c.scene, c.capture, c.seed)
        cap_dir = cap.path
        row["seconds_render"] = cap.seconds_render
        row["seconds_capture"] = time.perf_counter() - t0
        row["render_dir"] = str(cap.path)
        row["capture_key"] = cap.path.name

        stage = "preprocess"
        t0 = time.perf_counter()
        pre = _preprocess(cell, layout, cap.path)
        row["seconds_preprocess"] = time.perf_counter() - t0
        import cv2

        first = cv2.imread(str(next((pre / "images").glob("*.png"))), cv2.IMREAD_UNCHANGED)
        row["image_width"], row["image_height"] = first.shape[1], first.shape[0]

        stage = "reconstruction"
        try:
            result = reconstruct(pre / "images", cell_dir, c.reconstruction, c.seed, cache=cache)
        finally:
            if (cell_dir / "database.db").exists():
                row.update(database_statistics(cell_dir / "database.db"))
        for k, v in result.seconds.items():
            row[f"seconds_{k}"] = v
        row["images_extracted"] = result.counts.get("extracted")
        row["pairs_matched"] = result.counts.get("matched_pairs")
        row["n_models"] = result.n_models
        row["initial_pair"] = " ".join(result.initial_pair) if result.initial_pair else ""
        row["model_dir"] = str(result.model_dir)
        atomic_write_text(cell_dir / PROVENANCE, json.dumps(
            {"capture_key": cap.path.name, "render_dir": str(cap.path), "cell_id": cell.cell_id,
             "config_hash": row["config_hash"]}, indent=1, sort_keys=True))
        import pycolmap

        rec = pycolmap.Reconstruction(str(result.model_dir))
        row.update(model_statistics(rec))

        stage = "measurement"
        t0 = time.perf_counter()
        # The capture was verified when the cell started and is verified again when it ends.
        row.update(measure_reconstruction(rec, Truth(cap.path, verify=False), c.measurement.reference))
        row["seconds_measure"] = time.perf_counter() - t0
        if result.n_models > 1:
            row["measure_notes"] = (row.get("measure_notes", "") + "; " if row.get("measure_notes") else "") + \
                f"split reconstruction: {result.n_models} models, the largest measured"
        if not math.isfinite(row.get("mean_abs_pct_error") if row.get("mean_abs_pct_error") is not None else math.nan):
            # A model too partial to measure is a failed cell, not an ok row with a blank error.
            row.update(status="failed", failure_stage="measurement", failure_kind="scientific",
                       failure_reason=f"lengths unmeasurable, {row.get('registered', 0)} of "
                                      f"{c.capture.n_views} views registered: {row.get('measure_notes', '')}"[:400])
        # COLMAP and the measurement read these files after they were checked: one that changed
        # meanwhile (deleted, rewritten) would make a plausible row from the wrong images.
        _check_inputs(cap_dir, pre)
    except Exception as exc:  # failure is data, unless the machine or a cache entry is at fault
        if isinstance(exc, CacheCorrupt):
            raise
        if is_environment_error(exc, cell_dir, layout.cache):
            raise EnvironmentFault(f"cell {cell.cell_id}, stage {stage}: {type(exc).__name__}: {exc}") from exc
        try:  # an input changed under the cell (deleted or edited mid-run): heal, rerun
            _check_inputs(cap_dir, pre)
        except CacheCorrupt as damaged:
            raise damaged from exc
        if isinstance(exc, StageError):
            row.update(status="failed", failure_stage=exc.stage, failure_reason=exc.reason,
                       failure_kind="scientific")
        else:
            row.update(status="failed", failure_stage=stage, failure_reason=f"{type(exc).__name__}: {exc}",
                       failure_kind="scientific")
            (cell_dir / "traceback.txt").write_text(traceback.format_exc())
            logger.warning("cell %s failed in %s: %s", cell.cell_id, stage, exc)
    if row["status"] == "failed" and "registered" not in row:
        row.update(model_statistics(None))
    row["seconds_cell"] = time.perf_counter() - t_cell
    row.update(_versions())
    return row


def failed_row(cell: Cell, stage: str, reason: str, seconds: float | None = None) -> dict:
    """The row of a cell that never returned one of its own (timed out, or its process died)."""
    row = base_row(cell)
    row.update(status="failed", failure_stage=stage, failure_reason=reason, failure_kind="process")
    row.update(model_statistics(None))
    row["seconds_cell"] = seconds
    row.update(_versions())
    return row


def _clean(row: dict) -> dict:
    """JSON-safe copy: NaN becomes null, numpy scalars plain numbers."""
    out = {}
    for k, v in row.items():
        if isinstance(v, (np.floating, float)):
            v = None if not math.isfinite(float(v)) else float(v)
        elif isinstance(v, np.integer):
            v = int(v)
        out[k] = v
    return out


@dataclass(frozen=True)
class Plan:
    """The work a sweep implies, before any is done."""

    cells: int
    renders: int  # distinct (scene, optics, angle) Mitsuba renders
    captures: int
    preprocessed: int
    reconstructions: int


def plan(sweep: Sweep) -> Plan:
    renders = {(render_key(c.config.scene, c.config.capture), a)
               for c in sweep.cells for a in view_angles(c.config.capture)}
    captures = {capture_key(c.config.scene, c.config.capture, c.config.seed) for c in sweep.cells}
    pre = {preprocess_key(c) for c in sweep.cells}
    return Plan(len(sweep.cells), len(renders), len(captures), len(pre), len(sweep.cells))


def _guard(sweep: Sweep, layout: Layout, overwrite: bool) -> None:
    resolved = {"name": sweep.name, "cells": [
        {"cell_id": c.cell_id, "config": to_jsonable(c.config)} for c in sweep.cells]}
    text = json.dumps(resolved, indent=1, sort_keys=True)
    if layout.resolved.exists() and layout.resolved.read_text() != text and not overwrite:
        raise ConfigError([f"{layout.results}: holds results of a different configuration of "
                           f"this sweep; use --overwrite to replace them, or --out elsewhere"])
    layout.results.mkdir(parents=True, exist_ok=True)
    atomic_write_text(layout.resolved, text)
    import yaml

    atomic_write_text(layout.sweep_file, yaml.safe_dump(sweep.document, sort_keys=False))


FIRST_COLUMNS = ["cell_id", "seed", "status", "failure_stage", "failure_kind", "failure_reason", "angle_step",
                 "n_views", "registered", "mean_abs_pct_error"]


def write_table(rows: list[dict], layout: Layout) -> None:
    df = pd.DataFrame([_clean(r) for r in rows])
    cols = [c for c in FIRST_COLUMNS if c in df.columns] + [c for c in df.columns if c not in FIRST_COLUMNS]
    atomic_write_text(layout.table, df[cols].to_csv(index=False))
