"""Reconstruction stage: SIFT extraction, ring or exhaustive matching, incremental mapping.

:func:`main` takes a folder of images and a cell folder, writes ``database.db``, every model the
mapper made under ``sparse/<k>/`` (COLMAP's binary format, for any COLMAP tool), and
``colmap.log`` with everything COLMAP printed, and returns a :class:`ReconstructionResult`.
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from harness.machine import cuda_available, redirect_native_stderr
from harness.options import ReconstructionOptions


class StageError(RuntimeError):
    """A reconstruction that could not proceed, with the stage it stopped in."""

    def __init__(self, stage: str, reason: str):
        self.stage, self.reason = stage, reason
        super().__init__(f"{stage}: {reason}")


@dataclass
class ReconstructionResult:
    """What the mapper produced for one cell."""

    #: Folder of the largest model (most registered images); None when there is none.
    model_dir: Path | None
    #: How many separate models the mapper made; more than one is a split reconstruction.
    n_models: int
    #: Names of the images the mapper used to initialise, when its log said.
    initial_pair: tuple[str, str] | None
    seconds: dict[str, float] = field(default_factory=dict)
    #: Work actually done: images extracted and pairs matched (fewer than the cell's when cached).
    counts: dict[str, int] = field(default_factory=dict)
    #: Where SIFT extraction and matching ran (``cpu`` or ``cuda``).
    device: str = "cpu"

def ring_pairs(names: list[str], overlap: int) -> list[tuple[str, str]]:
    """Each view with its ``overlap`` successors around the turntable ring (wrapping)."""
    n = len(names)
    pairs = set()
    for i in range(n):
        for k in range(1, min(overlap, n - 1) + 1):
            j = (i + k) % n
            pairs.add((min(i, j), max(i, j)))
    return [(names[i], names[j]) for i, j in sorted(pairs)]


def _apply(obj, values) -> None:
    for key, value in values:
        setattr(obj, key, value)


def device_name(options: ReconstructionOptions) -> str:
    """``cpu`` or ``cuda``: where extraction and matching run for ``options.device``."""
    if options.device == "auto":
        return "cuda" if cuda_available() else "cpu"
    if options.device == "cuda" and not cuda_available():
        raise StageError("extraction", "reconstruction.device cuda needs pycolmap built with CUDA "
                         "(pycolmap-cuda12) and a CUDA device")
    return options.device


def _device(options: ReconstructionOptions):
    import pycolmap

    return pycolmap.Device.cuda if device_name(options) == "cuda" else pycolmap.Device.cpu


def extract(database: Path, image_dir: Path, names: list[str], options: ReconstructionOptions,
            camera_params: str = "") -> None:
    """SIFT keypoints and descriptors of ``names`` into ``database``, one shared camera (with
    ``camera_params``, COLMAP's comma-separated prior for its model)."""
    import pycolmap

    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = options.camera_model
    reader.camera_params = camera_params
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = options.num_threads
    extraction.sift.max_num_features = options.max_num_features
    _apply(extraction.sift, options.sift)
    pycolmap.extract_features(database, image_dir, image_names=names,
                              camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                              extraction_options=extraction, device=_device(options))


def _matching_options(options: ReconstructionOptions, seed: int):
    import pycolmap

    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = options.num_threads
    _apply(matching.sift, options.matching)
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = seed
    _apply(verification, options.verification)
    return matching, verification


def match_pairs(database: Path, pairs: list[tuple[str, str]], pairs_file: Path,
                options: ReconstructionOptions, seed: int) -> None:
    """Putative matches and verified two-view geometry of the listed image pairs only."""
    import pycolmap

    matching, verification = _matching_options(options, seed)
    pairs_file.write_text("".join(f"{a} {b}\n" for a, b in pairs))
    pairing = pycolmap.ImportedPairingOptions()
    pairing.match_list_path = str(pairs_file)
    pycolmap.match_image_pairs(database, matching_options=matching, pairing_options=pairing,
                               verification_options=verification, device=_device(options))


def _extraction_identity(options: ReconstructionOptions) -> dict:
    # What changes keypoints and descriptors (threads and camera model do not; the device does,
    # and is named only when it is not the CPU, so CPU entries keep their keys).
    ident = {"max_num_features": options.max_num_features, "sift": options.sift}
    if device_name(options) != "cpu":
        ident["device"] = device_name(options)
    return ident


def _matching_identity(options: ReconstructionOptions, seed: int, camera_params: str = "") -> dict:
    # Verification uses a prior camera's focal length (calibrated two-view geometry).
    ident = {"matching": options.matching, "verification": options.verification, "seed": seed,
             "camera_model": options.camera_model}
    # One matching thread gives the same matches whatever the batch (tested); more threads match
    # pairs concurrently, which COLMAP does not promise to reproduce (colmap/colmap#727) and which
    # once gave different bytes in CI. Such matches are keyed apart, so they never stand for a
    # single-threaded pair; single-threaded keys are unchanged.
    if options.num_threads > 1:
        ident["num_threads"] = options.num_threads
    if device_name(options) != "cpu":
        ident["device"] = device_name(options)
    if camera_params:
        ident["camera_params"] = camera_params
    return ident


def cached_features(database: Path, image_dir: Path, names: list[str], options: ReconstructionOptions,
                    cache, scratch: Path, camera_params: str = "") -> tuple[dict[str, str], int]:
    """Fill ``database`` with images and features, extracting only what ``cache`` lacks.

    Returns each image's feature key and how many images had to be extracted.
    """
    import pycolmap

    from harness.store.cache import file_digest
    from harness.store.keys import feature_key

    keys = {n: feature_key(file_digest(image_dir / n), _extraction_identity(options), pycolmap.__version__)
            for n in names}
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = options.camera_model
    reader.camera_params = camera_params
    pycolmap.Database.open(str(database)).close()
    pycolmap.import_images(database, image_dir, camera_mode=pycolmap.CameraMode.SINGLE,
                           image_names=names, options=reader)
    # Features are held in memory once read or extracted: an entry that disappears or is
    # damaged after it was checked cannot change what this cell sees.
    have = {n: cache.get_features(keys[n]) for n in names}
    missing = [n for n in names if have[n] is None]
    if missing:
        # Concurrent cells wanting the same images wait for whichever locked them first and
        # then read its features, instead of extracting them twice.
        with cache.locks("features", [keys[n] for n in missing]):
            for n in missing:
                have[n] = cache.get_features(keys[n])
            todo = [n for n in missing if have[n] is None]
            if todo:
                tmp = scratch / "extract.db"
                tmp.unlink(missing_ok=True)
                extract(tmp, image_dir, todo, options)
                db = pycolmap.Database.open(str(tmp))
                try:
                    for im in db.read_all_images():
                        d = db.read_descriptors(im.image_id)
                        have[im.name] = (db.read_keypoints(im.image_id), d.data, d.type.name)
                        cache.put_features(keys[im.name], *have[im.name])
                finally:
                    db.close()
                tmp.unlink(missing_ok=True)
    db = pycolmap.Database.open(str(database))
    try:
        for im in db.read_all_images():
            kp, desc, kind = have[im.name]
            db.write_keypoints(im.image_id, kp)
            db.write_descriptors(im.image_id, pycolmap.FeatureDescriptors(
                getattr(pycolmap.FeatureExtractorType, kind), desc))
    finally:
        db.close()
    return keys, len(missing)


def cached_matches(database: Path, pairs: list[tuple[str, str]], feature_keys: dict[str, str],
                   options: ReconstructionOptions, seed: int, cache, scratch: Path, camera_params: str = "") -> int:
    """Matches and two-view geometry of ``pairs`` into ``database``, matching only what
    ``cache`` lacks. Returns how many pairs had to be matched."""
    import pycolmap

    from harness.store.keys import match_key

    ident = _matching_identity(options, seed, camera_params)
    keys = {(a, b): match_key(feature_keys[a], feature_keys[b], ident, pycolmap.__version__) for a, b in pairs}
    hits = {p: cache.get_matches(keys[p]) for p in pairs}
    missing = [p for p in pairs if hits[p] is None]
    todo = []
    with cache.locks("matches", [keys[p] for p in missing]):
        for pair in missing:  # another process may have matched some while we waited
            hits[pair] = cache.get_matches(keys[pair])
            if hits[pair] is None:
                todo.append(pair)
        db = pycolmap.Database.open(str(database))
        try:
            ids = {im.name: im.image_id for im in db.read_all_images()}
            for (a, b), hit in hits.items():
                if hit is not None:
                    matches, geometry = hit
                    if matches is not None:
                        db.write_matches(ids[a], ids[b], matches)
                    if geometry is not None:
                        db.write_two_view_geometry(ids[a], ids[b], geometry)
        finally:
            db.close()
        if todo:
            match_pairs(database, todo, scratch / "pairs.txt", options, seed)
            db = pycolmap.Database.open(str(database))
            try:
                for a, b in todo:
                    i, j = ids[a], ids[b]
                    matches = db.read_matches(i, j) if db.exists_matches(i, j) else None
                    geometry = db.read_two_view_geometry(i, j) if db.exists_two_view_geometry(i, j) else None
                    cache.put_matches(keys[a, b], matches, geometry)
            finally:
                db.close()
    return len(todo)


def all_pairs(names: list[str]) -> list[tuple[str, str]]:
    return [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]


def camera_params(model: str, width: int, height: int, focal_px: float) -> str:
    """COLMAP's parameter string of ``model`` for a prior focal length, the principal point at
    the image centre and no distortion."""
    f, cx, cy = f"{focal_px:.6g}", f"{width / 2:.6g}", f"{height / 2:.6g}"
    params = {"SIMPLE_PINHOLE": [f, cx, cy], "PINHOLE": [f, f, cx, cy], "SIMPLE_RADIAL": [f, cx, cy, "0"],
              "RADIAL": [f, cx, cy, "0", "0"], "OPENCV": [f, f, cx, cy, "0", "0", "0", "0"]}
    return ",".join(params[model])


def main(image_dir: Path, cell_dir: Path, options: ReconstructionOptions, seed: int,
         cache=None, focal_ratio: float | None = None, camera: tuple[str, str] | None = None) -> ReconstructionResult:
    """Reconstruct the images in ``image_dir`` into ``cell_dir``; raise StageError on failure.

    ``camera``: a known calibration ``(COLMAP model, comma-separated parameters)`` for the
    images as they are, held fixed in bundle adjustment (``focal_ratio`` is then unused).

    ``focal_ratio`` (focal length / image width, e.g. from EXIF) becomes the camera's prior.

    With a :class:`harness.store.cache.StageCache`, features and matches already computed for the
    same image content and options (by any cell) are reused instead of recomputed.
    """
    import pycolmap

    database, sparse, log = _fresh_cell(cell_dir)
    names = sorted(p.name for p in image_dir.glob("*.png"))
    if len(names) < 2:
        raise StageError("extraction", f"{len(names)} image(s); a reconstruction needs at least 2")
    params = ""
    if camera is not None:  # a known calibration: its model and parameters, held fixed below
        options = dataclasses.replace(options, camera_model=camera[0])
        params = camera[1]
    elif focal_ratio:
        import cv2

        h, w = cv2.imread(str(image_dir / names[0]), cv2.IMREAD_UNCHANGED).shape[:2]
        params = camera_params(options.camera_model, w, h, focal_ratio * w)
    pycolmap.set_random_seed(seed)
    seconds: dict[str, float] = {}
    mapping = mapping_options(options, seed, fixed_camera=camera is not None)
    pairs = ring_pairs(names, options.overlap) if options.matcher == "sequential" else all_pairs(names)
    counts = {}
    with redirect_native_stderr(log):
        t0 = time.perf_counter()
        if cache is None:
            extract(database, image_dir, names, options, params)
            counts["extracted"] = len(names)
        else:
            keys, counts["extracted"] = cached_features(database, image_dir, names, options, cache, cell_dir, params)
        seconds["extract"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        if cache is None:
            match_pairs(database, pairs, cell_dir / "pairs.txt", options, seed)
            counts["matched_pairs"] = len(pairs)
        else:
            counts["matched_pairs"] = cached_matches(database, pairs, keys, options, seed, cache, cell_dir, params)
        seconds["match"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        models, initial = incremental_mapping(database, image_dir, sparse, mapping)
        seconds["map"] = time.perf_counter() - t0

    if not models:
        raise StageError("mapping", "the mapper made no model (no initial pair with enough "
                         "inliers and triangulation angle)")
    best = max(models, key=lambda k: (models[k].num_reg_images(), -k))
    return ReconstructionResult(model_dir=sparse / str(best), n_models=len(models),
                                initial_pair=initial, seconds=seconds, counts=counts, device=device_name(options))


def _fresh_cell(cell_dir: Path) -> tuple[Path, Path, Path]:
    """The cell's database, sparse folder and log, with nothing left from an earlier try (SQLite's
    journal beside a stale database would be replayed into the new one)."""
    cell_dir.mkdir(parents=True, exist_ok=True)
    database, sparse, log = cell_dir / "database.db", cell_dir / "sparse", cell_dir / "colmap.log"
    for stale in (database, database.with_name("database.db-wal"), database.with_name("database.db-shm"), log):
        stale.unlink(missing_ok=True)
    shutil.rmtree(sparse, ignore_errors=True)
    sparse.mkdir()
    return database, sparse, log


def mapping_options(options: ReconstructionOptions, seed: int, fixed_camera: bool = False):
    """pycolmap's incremental-mapping options for a cell: its threads and seed, the sweep's
    ``mapper`` options, and the intrinsics held fixed for a known camera (or the principal point
    refined where asked)."""
    import pycolmap

    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = options.num_threads
    mapping.mapper.num_threads = options.num_threads  # its own default is every core
    mapping.random_seed = seed
    if fixed_camera:
        mapping.ba_refine_focal_length = False
        mapping.ba_refine_principal_point = False
        mapping.ba_refine_extra_params = False
    elif options.refine_principal_point:
        mapping.ba_refine_principal_point = True
    _apply(mapping, options.mapper)
    return mapping


def incremental_mapping(database: Path, image_dir: Path, sparse: Path, options) -> tuple[dict, tuple | None]:
    """COLMAP's incremental mapper on ``database``; every model written to ``sparse/<k>/``.

    Returns the models by index and the initial image pair of model 0 (the first the mapper
    kept), as pycolmap's initial-pair callback reports it: the mapper may try and discard
    several initial pairs, and each attempt reuses the index of the model it would become, so
    the last pair recorded for index 0 is the one that model grew from. (The geometry is that of
    ``pycolmap.incremental_mapping``; point colours are averaged over all observations.)
    """
    import pycolmap

    manager = pycolmap.ReconstructionManager()
    initial: dict[int, tuple[str, ...]] = {}
    db = pycolmap.Database.open(str(database))
    try:
        pipeline = pycolmap.IncrementalPipeline(options, db, manager)

        def on_initial_pair() -> None:
            k = manager.size() - 1
            rec = manager.get(k)
            initial[k] = tuple(rec.images[i].name for i in rec.reg_image_ids())

        pipeline.add_callback(pycolmap.IncrementalPipelineCallback.INITIAL_IMAGE_PAIR_REG_CALLBACK, on_initial_pair)
        pipeline.run()
    finally:
        db.close()
    models = {}
    for k in range(manager.size()):
        rec = manager.get(k)
        rec.extract_colors_for_all_images(str(image_dir))
        (sparse / str(k)).mkdir(parents=True, exist_ok=True)
        rec.write(str(sparse / str(k)))
        models[k] = rec
    pair = initial.get(0)
    return models, (pair if pair is not None and len(pair) == 2 else None)
