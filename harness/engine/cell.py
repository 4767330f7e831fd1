"""One cell of a sweep: a configuration and seed run through its stages into one table row.

The stages (:data:`STAGES`) run in order by one small loop: ``capture`` (Mitsuba renders and the
sensor model), ``preprocess`` (the image chain), ``reconstruction`` (pycolmap's extraction,
matching and mapping, and the model's statistics), ``dense`` (depth maps fused into a dense
cloud, when the sweep turns it on) and ``measurement`` (the subject's lengths and the alignment
to ground truth, on the sparse points and on the dense cloud). Each stage is a function of the cell's state and its own
options, and adds its columns to the row.

Failure is data: a stage that raises gives a row with status ``failed``, its stage and reason,
and the sweep goes on. A fault of the machine is not data: it raises
:class:`~harness.errors.EnvironmentFault` and records nothing. A cell whose ``record.json``
exists for the same configuration hash is not run again, so an interrupted sweep resumes.
"""

from __future__ import annotations

import json
import logging
import math
import platform
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from harness._version import __version__
from harness.engine.results import base_row, clean_row
from harness.errors import CacheCorrupt, EnvironmentFault, FailureKind, Status, is_environment_error
from harness.options import (
    CaptureOptions,
    DenseOptions,
    MeasurementOptions,
    PreprocessStep,
    ReconstructionOptions,
    config_hash,
)
from harness.pipeline.early_geometry import first_images_geometry
from harness.pipeline.measure import Truth, measure_with_targets
from harness.pipeline.preprocess import preprocess_folder
from harness.pipeline.reconstruct import StageError, mapping_options
from harness.pipeline.reconstruct import main as reconstruct
from harness.pipeline.sfm_stats import database_statistics, model_statistics
from harness.render.capture import (
    CaptureResult,
    camera_prior,
    camera_prior_note,
    capture_key,
    make_capture,
    preprocess_key,
)
from harness.store.layout import PROVENANCE_FILE, Layout, atomic_write_text, images_dir
from harness.subjects import get_subject
from harness.sweep.grid import Cell

logger = logging.getLogger(__name__)

#: Keys a record must have to be taken as a cell's finished outcome.
RECORD_KEYS = ("cell_id", "config_hash", "seed", "status", "failure_stage", "failure_reason")
#: How often a cell whose cached inputs were found damaged is rerun after healing them.
MAX_HEALS = 2


def _versions() -> dict:
    import cv2
    import mitsuba
    import numpy
    import pycolmap

    from harness.machine import provenance
    from harness.render.variant import choose_variant

    return {"harness_version": __version__, "pycolmap_version": pycolmap.__version__,
            "mitsuba_version": mitsuba.__version__, "mitsuba_variant": choose_variant(),
            "python_version": platform.python_version(), "numpy_version": numpy.__version__,
            "opencv_version": cv2.__version__, **provenance(choose_variant())}


# --------------------------------------------------------------------------------------------
# The stages


@dataclass
class CellState:
    """What the stages of one cell hand on to each other."""

    cell: Cell
    layout: Layout
    cache: Any  # a harness.store.cache.StageCache, or None to recompute features and matches
    row: dict
    capture: CaptureResult | None = None
    preprocessed: Path | None = None
    model: Any = None  # the measured pycolmap.Reconstruction
    n_models: int = 0
    dense: Any = None  # the dense cloud (harness.store.ply.DenseCloud) when the dense stage ran

    @property
    def folder(self) -> Path:
        return self.layout.cell_dir(self.cell.cell_id)

    @property
    def inputs(self) -> tuple[Path | None, Path | None]:
        """The cached folders the cell reads, each guarded by its manifest."""
        return (self.capture.path if self.capture else None), self.preprocessed


def capture_stage(state: CellState, options: CaptureOptions) -> None:
    """The render folder of (scene, capture, seed): renders and the sensor model, cached."""
    c = state.cell.config
    t0 = time.perf_counter()
    cap = make_capture(state.layout, c.scene, options, c.seed)
    state.capture = cap
    state.row.update(seconds_render=cap.seconds_render, seconds_capture=time.perf_counter() - t0,
                     render_dir=str(cap.path), capture_key=cap.path.name)
    if not get_subject(c.scene.type).rendered:  # photographs: as many as the capture took
        state.row["n_views"] = cap.n_views


def preprocess_stage(state: CellState, steps: tuple[PreprocessStep, ...]) -> None:
    """The capture's images through the chain, made (or remade, when damaged) under a lock."""
    import cv2

    from harness.store.cache import ensure_folder
    from harness.store.integrity import write_manifest

    t0 = time.perf_counter()
    key = preprocess_key(state.cell.config)
    pre = state.layout.preprocessed_dir(key)

    def build():
        preprocess_folder(images_dir(state.capture.path), images_dir(pre), steps)
        write_manifest(pre, {"preprocess_key": key})

    ensure_folder(state.layout.cache, "preprocessed", key, pre, build)
    state.preprocessed = pre
    state.row["seconds_preprocess"] = time.perf_counter() - t0
    first = cv2.imread(str(next(images_dir(pre).glob("*.png"))), cv2.IMREAD_UNCHANGED)
    state.row["image_width"], state.row["image_height"] = first.shape[1], first.shape[0]


def reconstruction_stage(state: CellState, options: ReconstructionOptions) -> None:
    """Extraction, matching and mapping with pycolmap; the database's and model's statistics."""
    import pycolmap

    row, folder = state.row, state.folder
    camera = known_camera(state) if options.intrinsics == "known" else None
    def early_statistics() -> None:  # the early predictors' figures, from the cell's database
        if (folder / "database.db").exists():
            row.update(database_statistics(folder / "database.db"))
            row.update(first_images_geometry(folder / "database.db", mapping_options(
                options, state.cell.config.seed, fixed_camera=camera is not None)))

    try:
        result = reconstruct(images_dir(state.preprocessed), folder, options, state.cell.config.seed,
                             cache=state.cache, focal_ratio=camera_prior(state.capture.path), camera=camera)
    except BaseException:
        # Recorded where the mapping failed too, but never in place of that failure: a fault
        # while reading them is logged and the cell fails for its own reason.
        try:
            early_statistics()
        except Exception:
            logger.warning("%s: the first images' statistics could not be read after the reconstruction "
                           "failed", state.cell.cell_id, exc_info=True)
        raise
    early_statistics()
    for k, v in result.seconds.items():
        row[f"seconds_{k}"] = v
    note = camera_prior_note(state.capture.path)
    if note:  # an absurd EXIF focal length, ignored: say so in the row
        row["camera_prior_note"] = note
    row["images_extracted"] = result.counts.get("extracted")
    row["pairs_matched"] = result.counts.get("matched_pairs")
    row["extract_device"] = row["match_device"] = result.device
    row["n_models"] = state.n_models = result.n_models
    row["initial_pair"] = " ".join(result.initial_pair) if result.initial_pair else ""
    row["model_dir"] = str(result.model_dir)
    cap = state.capture
    atomic_write_text(folder / PROVENANCE_FILE, json.dumps(
        {"capture_key": cap.path.name, "render_dir": str(cap.path), "cell_id": state.cell.cell_id,
         "config_hash": row["config_hash"]}, indent=1, sort_keys=True))
    state.model = pycolmap.Reconstruction(str(result.model_dir))
    row.update(model_statistics(state.model))


def dense_stage(state: CellState, options: DenseOptions) -> None:
    """Depth maps of every registered view fused into ``dense.ply`` (harness.pipeline.dense), cached by
    model, images and options; nothing when the sweep leaves the stage off."""
    if not options.enabled:
        return
    from harness.pipeline import dense

    t0 = time.perf_counter()
    model_dir = Path(state.row["model_dir"])
    try:  # the preprocessed folder is named by its key (preprocess_stage)
        cloud = dense.main(state.model, model_dir, images_dir(state.preprocessed), state.folder, options,
                           state.preprocessed.name, state.cache)
    except dense.DenseError as exc:
        raise StageError("dense", str(exc)) from None
    state.dense = cloud
    row = state.row
    row["dense_backend"] = cloud.backend
    row["dense_points"] = len(cloud)
    for k, v in cloud.seconds.items():
        row[f"seconds_{k}"] = v
    row["seconds_dense"] = time.perf_counter() - t0


def known_camera(state: CellState) -> tuple[str, str]:
    """The truth model's camera of the cell's photographs, scaled to their preprocessed size:
    ``(COLMAP model, parameters)``. StageError when the photographs have several cameras (one
    is shared by every view) or the true camera cannot be scaled to them."""
    import cv2

    from harness.render.capture import photo_sources
    from harness.truth.cameras import read_truth, scaled_camera

    scene = state.cell.config.scene
    truth = read_truth(Path(scene.truth.model), scene.truth.units)
    index = truth.index()
    cams = {truth.cameras[index[name]] for name in photo_sources(state.capture.path).values()}
    if len(cams) != 1:
        raise StageError("reconstruction", f"intrinsics: known takes one camera for every photograph; the truth "
                                           f"model has {len(cams)} for these")
    first = sorted(images_dir(state.preprocessed).glob("*.png"))[0]
    h, w = cv2.imread(str(first), cv2.IMREAD_UNCHANGED).shape[:2]
    try:
        return scaled_camera(cams.pop(), w, h)
    except ValueError as exc:
        raise StageError("reconstruction", f"intrinsics: known: {exc}") from None


def measurement_stage(state: CellState, options: MeasurementOptions) -> None:
    """The subject's lengths and the alignment to ground truth, and the scale bars of its
    targets; a model too partial to measure is a failed cell, not an ok row with a blank error.

    A subject with no lengths of its own (a mesh, photographs) takes the bars' mean |%E| as its
    error; photographs have no ground truth, so only the targets measure them.
    """
    row = state.row
    t0 = time.perf_counter()
    scene = state.cell.config.scene
    # The capture was verified when the cell started and is verified again when it ends.
    cls = get_subject(scene.type)  # the sweep's own subject: the folder's record is compared with it
    truth = Truth(state.capture.path, verify=False, subject=cls) if cls.rendered else None
    columns, detail = measure_with_targets(state.model, scene, state.capture.path, truth, options.reference,
                                           options.target_gate_px, state.dense, options.alignment)
    row.update(columns)
    if detail is not None:
        atomic_write_text(state.folder / "targets.json", json.dumps(detail, indent=1))
    row["seconds_measure"] = time.perf_counter() - t0
    if state.n_models > 1:
        row["measure_notes"] = (row.get("measure_notes", "") + "; " if row.get("measure_notes") else "") + \
            f"split reconstruction: {state.n_models} models, the largest measured"
    errors = [row.get("mean_abs_pct_error"), row.get("dense_mean_abs_pct_error")]
    if not any(math.isfinite(e) for e in errors if e is not None):
        row.update(status=Status.FAILED, failure_stage="measurement", failure_kind=FailureKind.SCIENTIFIC,
                   failure_reason=f"lengths unmeasurable, {row.get('registered', 0)} of "
                                  f"{row.get('n_views', state.cell.config.capture.n_views)} views registered: "
                                  f"{row.get('measure_notes', '')}"[:400])


@dataclass(frozen=True)
class Stage:
    """One step of a cell: its name in the table, the CellConfig field holding its options,
    and the function that runs it."""

    name: str
    section: str
    run: Callable[[CellState, Any], None]


STAGES = (
    Stage("capture", "capture", capture_stage),
    Stage("preprocess", "preprocess", preprocess_stage),
    Stage("reconstruction", "reconstruction", reconstruction_stage),
    Stage("dense", "dense", dense_stage),
    Stage("measurement", "measurement", measurement_stage),
)


# --------------------------------------------------------------------------------------------
# Running a cell


def saved_record(cell: Cell, layout: Layout) -> dict | None:
    """The cell's record when it exists, is whole and is for the same configuration, else None
    (a damaged or foreign record is set aside with a warning and the cell runs again)."""
    from harness.store.integrity import read_sealed_json

    record = layout.cell_dir(cell.cell_id) / "record.json"
    try:
        saved = read_sealed_json(record)
    except FileNotFoundError:
        return None
    except (CacheCorrupt, OSError) as exc:
        logger.warning("cell %s: its record is damaged and the cell will run again (%s)", cell.cell_id, exc)
        return None
    if any(k not in saved for k in RECORD_KEYS) or saved.get("status") not in tuple(Status):
        logger.warning("cell %s: its record lacks %s; the cell will run again", cell.cell_id,
                       ", ".join(k for k in RECORD_KEYS if k not in saved) or "a valid status")
        return None
    if saved.get("config_hash") != config_hash(cell.config):
        return None
    if saved.get("capture_key") and saved["capture_key"] != capture_key(cell.config.scene, cell.config.capture,
                                                                         cell.config.seed):
        # The same options over changed files (a mesh or a folder of photographs edited in place).
        logger.info("cell %s: its input files changed since it ran; it will run again", cell.cell_id)
        return None
    return saved


def write_record(cell: Cell, layout: Layout, row: dict) -> dict:
    from harness.store.integrity import write_sealed_json

    # Key order is kept (not sorted) so a resumed sweep writes the table with the same columns.
    row = clean_row(row)
    write_sealed_json(layout.cell_dir(cell.cell_id) / "record.json", row)
    return row


def run_cell(cell: Cell, layout: Layout, cache: bool = True) -> dict:
    """Run one cell end to end, write its ``record.json`` and return its row.

    Never raises for a scientific failure: that is a row with status ``failed``. A damaged
    cache entry is recomputed and the cell rerun; a fault of the machine (disk full, a refused
    permission, an entry that stays damaged) raises :class:`EnvironmentFault` and records
    nothing, so the next run retries the cell. Holds the cell folder's lock, so two processes
    never work on one cell; a cell another process finished meanwhile is returned as recorded.
    ``cache=False`` recomputes features and matches.
    """
    from harness.store.cache import StageCache, lock

    cell_dir = layout.cell_dir(cell.cell_id)
    cell_dir.mkdir(parents=True, exist_ok=True)
    with lock(cell_dir / ".lock"):
        done = saved_record(cell, layout)
        if done is not None:
            return done
        _clean_cell_folder(cell_dir)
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


def _clean_cell_folder(cell_dir: Path) -> None:
    """Empty a cell folder that holds no record (but its lock): what a run that stopped half
    way left (a half-written database after a full disk, a partial model) must never be read
    by the next one, which then gives the table a clean run gives."""
    import shutil

    for entry in cell_dir.iterdir():
        if entry.name == ".lock":
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _damaged(*folders: Path | None) -> list[str]:
    from harness.store.integrity import verify_manifest

    return [p for f in folders if f is not None for p in verify_manifest(f)]


def _check_inputs(*folders: Path | None) -> None:
    """Raise CacheCorrupt for the first of ``folders`` that no longer matches its manifest."""
    for folder in folders:
        problems = _damaged(folder) if folder is not None else []
        if problems:
            raise CacheCorrupt(folder, "; ".join(problems[:3]))


def _run_stages(cell: Cell, layout: Layout, cache) -> dict:
    """The cell's row: every stage in order; the first that raises ends the cell as failed."""
    state = CellState(cell, layout, cache, base_row(cell))
    row = state.row
    t_cell = time.perf_counter()
    stage = STAGES[0]
    try:
        for stage in STAGES:
            stage.run(state, getattr(cell.config, stage.section))
        # COLMAP and the measurement read these files after they were checked: one that changed
        # meanwhile (deleted, rewritten) would make a plausible row from the wrong images.
        _check_inputs(*state.inputs)
    except Exception as exc:  # failure is data, unless the machine or a cache entry is at fault
        if isinstance(exc, CacheCorrupt):
            raise
        if is_environment_error(exc, state.folder, layout.cache):
            raise EnvironmentFault(f"cell {cell.cell_id}, stage {stage.name}: {type(exc).__name__}: {exc}") from exc
        try:  # an input changed under the cell (deleted or edited mid-run): heal, rerun
            _check_inputs(*state.inputs)
        except CacheCorrupt as damaged:
            raise damaged from exc
        if isinstance(exc, StageError):
            row.update(status=Status.FAILED, failure_stage=exc.stage, failure_reason=exc.reason,
                       failure_kind=FailureKind.SCIENTIFIC)
        else:
            row.update(status=Status.FAILED, failure_stage=stage.name, failure_reason=f"{type(exc).__name__}: {exc}",
                       failure_kind=FailureKind.SCIENTIFIC)
            (state.folder / "traceback.txt").write_text(traceback.format_exc())
            logger.warning("cell %s failed in %s: %s", cell.cell_id, stage.name, exc)
    if row["status"] == Status.FAILED and "registered" not in row:
        row.update(model_statistics(None))
    row["seconds_cell"] = time.perf_counter() - t_cell
    row.update(_versions())
    return row


def failed_row(cell: Cell, stage: str, reason: str, seconds: float | None = None) -> dict:
    """The row of a cell that never returned one of its own (timed out, or its process died)."""
    row = base_row(cell)
    row.update(status=Status.FAILED, failure_stage=stage, failure_reason=reason, failure_kind=FailureKind.PROCESS)
    row.update(model_statistics(None))
    row["seconds_cell"] = seconds
    row.update(_versions())
    return row
