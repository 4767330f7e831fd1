"""Capture stage: rendered radiance -> the camera's 8-bit images, plus the ground truth.

A *render folder* (what ``harness measure --scene`` takes) holds::

    images/view_000.png ...     8-bit sRGB images as the camera recorded them
    labels/view_000.png ...     per-pixel part label (ground_truth.json's "parts" names them)
    positions/view_000.npz ...  per-pixel object-frame position in mm, as quantised depth along
                                the pixel-centre rays (harness.render.groundtruth); read with
                                load_positions. The render's own file, linked, not copied
    ground_truth.json           scene and capture options, seed, intrinsics, every pose, lengths
    gt_model/                   the ground-truth reconstruction as a COLMAP model

Mitsuba renders one pinhole view per turntable angle, cached by everything that affects it, so
angle steps that are multiples of a rendered step, and cells differing only in sensor noise,
seed or later stages, reuse the same renders. The sensor model applied here, per view and seed:
lens distortion (OpenCV's k1, k2, p1, p2, by resampling), exposure, shot noise (Poisson, approximated
as Gaussian with variance = electrons) and read noise (Gaussian, ``noise`` x full scale),
clipping at full scale, sRGB encoding and 8-bit quantisation; and, each off by default, the
camera effects of :func:`sensor` (drifting exposure and white balance, vignetting, lateral
chromatic aberration, a Bayer filter with demosaicing, JPEG compression).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from harness.errors import CacheCorrupt, ConfigError
from harness.geometry import Camera, first_in_voxel
from harness.options import CaptureOptions, hash_form, to_jsonable
from harness.render import groundtruth
from harness.render.folder import load_positions, load_render, load_truth, positions_file
from harness.render.rig import Renderer, camera_pose, intrinsics
from harness.render.sensor import RADIANCE_SCALE, _distortion_maps, sensor
from harness.render.truthmodel import write_gt_model
from harness.render.views import link_or_copy, share_view, shared_view
from harness.store import keys
from harness.store.integrity import atomic_write_bytes, content_digest, save_npz, write_image, write_manifest
from harness.store.layout import (
    IMAGES,
    LABELS,
    POSITIONS,
    Layout,
    atomic_write_text,
    images_dir,
    render_file,
    view_name,
)
from harness.subjects import get_subject, subject_for
from harness.subjects.base import SubjectOptions
from harness.targets.detect import detect_capture
from harness.targets.markers import true_corners

logger = logging.getLogger(__name__)

#: Options that only the sensor model uses; they do not change the Mitsuba render.
SENSOR_ONLY = ("angle_step", "start_angle_deg", "sensor_seed", "noise", "full_well", "exposure", "k1", "k2", "p1", "p2", "cos4_falloff", "vignetting",
               "chromatic_aberration", "bayer", "jpeg_quality", "exposure_drift", "white_balance_drift")


def render_key(scene: SubjectOptions, capture: CaptureOptions) -> str:
    """Hash of everything a Mitsuba render depends on: the subject's options and VERSION (bumped
    with any change to what it generates), the optics and Mitsuba's version."""
    import mitsuba

    # Options added later are left out at their defaults, so renders made before they existed
    # keep their keys (see options.opt).
    optics = {f.name: getattr(capture, f.name) for f in dataclasses.fields(capture)
              if f.name not in SENSOR_ONLY
              and not (f.metadata.get("omit_default") and getattr(capture, f.name) == f.default)}
    if capture.softboxes > 0:  # a rig with area lights: how they are rendered
        optics["area_lights"] = keys.AREA_LIGHTS_VERSION
    # A scene without targets or files is keyed as it always was (stable_hash takes a dataclass
    # inside a dict by its repr, in which targets does not appear), so old renders stay valid;
    # one whose later options (a material) are set, by its JSON form, which names them.
    scene_key: Any = hash_form(scene)
    files = getattr(get_subject(scene.type), "path_options", ())
    if getattr(scene, "targets", None) is not None or files:
        scene_key = to_jsonable(scene)
        if scene.targets is not None:  # the markers are drawn; the bars' lengths are not
            scene_key["targets"] = scene.targets.placement()
        for key in files:  # a file's content, not its name
            scene_key[f"{key}_sha256"] = content_digest(getattr(scene, key))
        contents = scene.content_keys() if hasattr(scene, "content_keys") else {}
        sides = contents.get("side_files")  # an OBJ's material and texture images
        if sides:
            scene_key["side_files_sha256"] = sides
    from harness.machine import render_code
    from harness.render.variant import choose_variant

    return keys.render_key(scene_key, get_subject(scene.type).VERSION, optics, mitsuba.__version__,
                           render_code(choose_variant()))


def is_rendered(scene: SubjectOptions) -> bool:
    return get_subject(scene.type).rendered


def capture_key(scene: SubjectOptions, capture: CaptureOptions, seed: int) -> str:
    if not is_rendered(scene):  # photographs: which ones, by content; no sensor model, no seed
        from harness.subjects.photos import photo_files

        photos = [(f.name, content_digest(f)) for f in photo_files(Path(scene.images))]
        ring = getattr(scene, "angles", "")  # an irregular ring: which photographs, by their angles
        return keys.photo_capture_key(photos, scene.angle_step, scene.targets.dictionary if scene.targets else None,
                                      capture.angle_step, content_digest(Path(ring)) if ring else None,
                                      scene.subsample if ring else None)
    return keys.rendered_capture_key(render_key(scene, capture), hash_form(capture), seed)


def preprocess_key(config) -> str:
    """Key of a capture after a cell's preprocessing chain (``config``: a CellConfig)."""
    return keys.preprocess_key(capture_key(config.scene, config.capture, config.seed), config.preprocess)


def view_angles(capture: CaptureOptions) -> list[float]:
    """The turntable angle of each view: from the start angle, one angle step apart."""
    return [round(capture.start_angle_deg + i * capture.angle_step, 6) for i in range(capture.n_views)]


@dataclass(frozen=True)
class CaptureResult:
    path: Path
    n_views: int
    rendered: int  # views Mitsuba had to render (0 when all came from the cache)
    seconds_render: float


def render_views(layout: Layout, scene: SubjectOptions, capture: CaptureOptions,
                 angles: list[float] | None = None) -> tuple[Path, int, float]:
    """Render every missing angle of ``capture`` (or of ``angles``); return the render folder,
    how many views this call rendered and the seconds it took.

    Each angle is rendered under its own lock, so processes sharing a render folder split the
    views between them and never render one twice.
    """
    import time

    from harness.store.cache import artifact_lock

    key = render_key(scene, capture)
    folder = layout.render_dir(key)
    folder.mkdir(parents=True, exist_ok=True)
    angles = view_angles(capture) if angles is None else angles

    def done(angle):
        return render_file(folder, angle, ".npz").exists()

    if all(done(a) for a in angles):
        return folder, 0, 0.0
    t0 = time.perf_counter()
    renderer = None
    rendered = 0
    try:
        for angle in angles:
            if done(angle):
                continue
            with artifact_lock(layout.cache, "renders", f"{key}-{render_file(folder, angle, '').name}"):
                if done(angle):
                    continue
                if renderer is None:
                    renderer = Renderer(subject_for(scene), capture)
                rgb, pos, labels = renderer.render(angle)
                code = np.clip(np.rint(rgb * RADIANCE_SCALE), 0, 65535).astype(np.uint16)
                ok, png = cv2.imencode(".png", code[..., ::-1])
                if not ok:
                    raise OSError(f"cannot encode the render of {angle} degrees")
                atomic_write_bytes(render_file(folder, angle, ".png"), png.tobytes())
                R, t = camera_pose(renderer.subject, capture, angle)
                cam = intrinsics(capture)  # the render is the pinhole; distortion comes later
                # The npz (with the PNG's checksum) is written last: it marks the angle complete.
                save_npz(render_file(folder, angle, ".npz"), compress=True, labels=labels,
                         png_sha256=np.array(hashlib.sha256(png.tobytes()).hexdigest()),
                         **groundtruth.encode(pos, R, t, cam.f, cam.cx, cam.cy))
                rendered += 1
    finally:
        if renderer is not None:
            renderer.close()
    return folder, rendered, time.perf_counter() - t0


def _render_or_heal(layout: Layout, scene: SubjectOptions, capture: CaptureOptions, folder: Path, angle: float):
    """The render of ``angle``; a damaged one is deleted and rendered again (once)."""
    try:
        return load_render(folder, angle)
    except CacheCorrupt as exc:
        logger.warning("re-rendering a damaged render: %s", exc)
        for suffix in (".npz", ".png"):
            render_file(folder, angle, suffix).unlink(missing_ok=True)
    render_views(layout, scene, capture, [angle])
    return load_render(folder, angle)  # still damaged: the disk is at fault, and that is raised


def make_capture(layout: Layout, scene: SubjectOptions, capture: CaptureOptions, seed: int) -> CaptureResult:
    """Ensure the render folder for (scene, capture, seed) exists; return where it is."""
    from harness.store.cache import ensure_folder

    key = capture_key(scene, capture, seed)
    folder = layout.capture_dir(key)
    build = _photo_capture if not is_rendered(scene) else _make_capture
    made = ensure_folder(layout.cache, "captures", key, folder,
                         lambda: build(folder, layout, scene, capture, seed, key))
    if made is None and not is_rendered(scene):  # photographs: as many as the capture took
        try:
            return CaptureResult(folder, len(json.loads((folder / PHOTOS_FILE).read_text())["views"]), 0, 0.0)
        except (OSError, ValueError, KeyError, TypeError):
            pass
    return made or CaptureResult(folder, capture.n_views, 0, 0.0)


def sensor_view_keys(scene: SubjectOptions, capture: CaptureOptions, seed: int) -> list[str]:
    """The cache key of each view of a rendered capture after the sensor model
    (:func:`harness.store.keys.sensor_view_key`), in view order; a coarser angle step's keys are
    a subset of a finer one's."""
    rkey = render_key(scene, capture)
    sensor_form = {k: v for k, v in to_jsonable(capture).items() if k != "angle_step"}
    noise = seed if capture.sensor_seed < 0 else capture.sensor_seed  # a trial may hold the sensor still
    return [keys.sensor_view_key(rkey, sensor_form, noise, angle) for angle in view_angles(capture)]


def _make_capture(folder: Path, layout: Layout, scene: SubjectOptions, capture: CaptureOptions,
                  seed: int, key: str) -> CaptureResult:
    n = capture.n_views
    subject = subject_for(scene)
    renders, rendered, seconds = render_views(layout, scene, capture)
    for sub in (IMAGES, LABELS, POSITIONS):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    cam = intrinsics(capture)
    maps = _distortion_maps(cam) if cam.distorted else None
    views = []
    noise = seed if capture.sensor_seed < 0 else capture.sensor_seed  # a trial may hold the sensor still
    shared = 0
    # Noise is seeded by the turntable angle, not the view's index, so a view at 6 degrees is
    # the same photograph in a 3-degree and a 6-degree set: coarser angle steps are subsets of
    # finer ones (as if one capture were subsampled) and share features and matches, and the
    # view itself, made once (cache/views) and linked into every capture that holds it.
    for i, (angle, view_key) in enumerate(zip(view_angles(capture), sensor_view_keys(scene, capture, seed))):
        radiance, truth = _render_or_heal(layout, scene, capture, renders, angle)
        name = view_name(i)
        if shared_view(layout.cache, view_key, folder, name):
            shared += 1
        else:
            _write_view(folder, name, radiance, truth["labels"], capture, cam, maps, noise, angle)
            share_view(layout.cache, view_key, folder, name)
        link_or_copy(render_file(renders, angle, ".npz"), positions_file(folder, name))
        R, t = camera_pose(subject, capture, angle)
        views.append({"name": name, "angle_deg": angle, "R": R.tolist(), "t": t.tolist()})
    write_gt_model(folder / "gt_model", subject, cam, views, folder)
    import mitsuba

    from harness.render.variant import choose_variant

    truth = {
        "scene": to_jsonable(scene),
        "capture": dataclasses.asdict(capture),
        "seed": seed,
        "camera": dataclasses.asdict(cam),
        "views": views,
        "parts": {str(i): name for name, i in subject.part_ids().items()},
        "lengths_mm": subject.known_lengths(),
        "diagonal_mm": subject.diagonal_mm(),
        **({"targets_corners_mm": {str(k): c.tolist() for k, c in _true_corners(scene, capture, subject).items()}}
           if scene.targets is not None else {}),
        "mitsuba": {"version": mitsuba.__version__, "variant": choose_variant()},
        "capture_key": key,
    }
    atomic_write_text(folder / "ground_truth.json", json.dumps(truth, indent=1, sort_keys=True))
    if scene.targets is not None:  # once per capture, not once per cell
        detect_capture(folder, scene.targets.dictionary)
    # Written last: its presence marks the folder complete, and its checksums guard every file.
    write_manifest(folder, {"capture_key": key})
    logger.debug("capture %s: %d views (%d rendered, %d shared with other captures)", folder.name, n, rendered, shared)
    return CaptureResult(folder, n, rendered, seconds)


def _write_view(folder: Path, name: str, radiance: np.ndarray, labels: np.ndarray, capture: CaptureOptions,
                cam: Camera, maps, noise: int, angle: float) -> None:
    """One view through the lens's distortion (``maps``) and the sensor model, its image and
    labels written to the capture ``folder`` as ``name``."""
    if maps is not None:  # the positions are carried over when read (load_positions)
        radiance = cv2.remap(radiance, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        labels = cv2.remap(labels, *maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    image = sensor(radiance, capture, np.random.default_rng([noise, round(angle * 1000)]), cam,
                   np.random.default_rng([noise, round(angle * 1000), 1]))
    write_image(images_dir(folder) / name, image[..., ::-1])
    write_image(folder / LABELS / name, labels)


def _true_corners(scene: SubjectOptions, capture: CaptureOptions, subject) -> dict:
    """Every marker's true corners in the object frame: those printed on the disc where the disc
    is (a subject placed off centre has the disc off its axis, harness.render.rig.placement)."""
    from harness.render.rig import placement

    corners = true_corners(scene.targets, subject.flat_faces())
    p = placement(capture)
    if p is not None:
        for m in scene.targets.markers:
            if m.on == "turntable":
                corners[m.id] = corners[m.id] @ p[:3, :3].T + p[:3, 3]
    return corners


#: What a capture of photographs records beside its images: each view's source file and angle,
#: and the camera prior from EXIF.
PHOTOS_FILE = "photos.json"


def _photo_capture(folder: Path, layout: Layout, scene: SubjectOptions, capture: CaptureOptions,
                   seed: int, key: str) -> CaptureResult:
    """A capture of photographs: every k-th of the folder (k = capture step / folder step),
    decoded and written as PNG under the capture's view names, with where each came from."""
    import time

    from harness.subjects.photos import choose, exif_focal, to_png

    t0 = time.perf_counter()
    images_dir(folder).mkdir(parents=True, exist_ok=True)
    chosen, skipped = choose(scene, capture.angle_step)
    views, size = [], None
    for i, (angle, source) in enumerate(chosen):
        try:
            image = to_png(source)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{source}: cannot be decoded ({exc})") from None
        if size is None:
            size = image.shape[:2]
        elif image.shape[:2] != size:
            raise ValueError(f"{source}: {image.shape[1]} x {image.shape[0]} px, not {size[1]} x {size[0]} as the first")
        name = view_name(i)
        write_image(images_dir(folder) / name, image)
        views.append({"name": name, "angle_deg": angle if math.isfinite(angle) else None, "source": str(source)})
    focal, focal_note = exif_focal(chosen[0][1], size[1], size[0]) if chosen else (None, "")
    atomic_write_text(folder / PHOTOS_FILE, json.dumps(
        {"images": scene.images, "folder_step": scene.angle_step,
         "angle_step": capture.angle_step if (scene.angle_step or scene.subsample) else None,
         "width": int(size[1]), "height": int(size[0]), "focal_px": focal, "focal_note": focal_note,
         "views": views, "skipped": skipped, "capture_key": key}, indent=1, allow_nan=False))
    if scene.targets is not None:  # once per capture, not once per cell
        detect_capture(folder, scene.targets.dictionary)
    write_manifest(folder, {"capture_key": key})
    return CaptureResult(folder, len(views), 0, time.perf_counter() - t0)


def export_destinations(photos: Path, name: str) -> tuple[Path, Path, Path, Path]:
    """Where :func:`export_photos` puts capture ``name`` in folder ``photos``: its folder of
    photographs, and beside it its targets file, its true cameras (a COLMAP text model, mm) and
    its reference scan (a PLY of the subject's true surface, mm)."""
    photos = Path(photos)
    return photos / name, photos / f"{name}-targets.yaml", photos / f"{name}-truth", photos / f"{name}-scan.ply"


def scan_points(capture: Path, truth: dict, voxel_mm: float = 0.25) -> np.ndarray:
    """A reference scan of a render: the true position of every pixel that sees the subject (not
    the turntable, the backdrop or nothing), in every view, one point per ``voxel_mm`` cube
    (the first in view and pixel order): the visible surface as a structured-light scanner of
    that resolution would give it, in the object frame (mm)."""
    from harness.subjects.base import RIG_PARTS

    cam = Camera(**truth["camera"])
    ids = [int(i) for i, name in truth["parts"].items() if name not in RIG_PARTS]
    points = []
    for view in truth["views"]:
        labels = cv2.imread(str(Path(capture) / "labels" / view["name"]), cv2.IMREAD_UNCHANGED)
        seen = load_positions(Path(capture), view["name"], cam)[np.isin(labels, ids)].astype(float)
        seen = seen[np.isfinite(seen).all(axis=1)]
        points.append(seen[first_in_voxel(seen, voxel_mm)])  # one a voxel per view, in pixel order
    if not points:
        return np.zeros((0, 3))
    every = np.concatenate(points)
    return every[first_in_voxel(every, voxel_mm)]  # the first view's point of each voxel


def export_photos(capture: Path, out: Path) -> Path:
    """A rendered capture's images as a plain folder of photographs (``IMG_0001.png`` ..., in
    turntable order, no ground truth), with ``targets.yaml`` giving every bar its exact length
    as a lab would enter its calipers' numbers (and no placement: photographs have none), and the
    ground truth a real set carries: the true cameras as a COLMAP text model (``-truth/``, in mm,
    named as the photographs) and the subject's visible surface as a reference scan
    (``-scan.ply``, mm; :func:`scan_points`). ``scene.truth: {model: ..-truth, units: mm, cloud: ..-scan.ply}`` then
    sweeps the folder as a lab's calibrated set.

    ``out`` and its targets file must not exist (ConfigError; nothing is overwritten): the
    photographs are written into a scratch folder beside it and renamed into place, so a failed
    export leaves no half folder."""
    import shutil
    import tempfile

    import yaml

    truth = load_truth(capture)
    out = Path(out)
    folder, targets_file, truth_dir, scan_file = export_destinations(out.parent, out.name)
    for p in (folder, targets_file, truth_dir, scan_file):
        if os.path.lexists(p):
            raise ConfigError([f"{p}: exists; harness never overwrites exported photographs or their targets file"])
    out.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        for i, view in enumerate(truth["views"], start=1):
            shutil.copyfile(images_dir(capture) / view["name"], scratch / f"IMG_{i:04d}.png")
        os.rename(scratch, folder)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    from harness.truth.cameras import write_scan, write_truth_model

    cam = Camera(**truth["camera"])
    model, params = cam.colmap()
    views = truth["views"]
    write_truth_model(truth_dir, [f"IMG_{i:04d}.png" for i in range(1, len(views) + 1)],
                      [np.array(v["R"], float) for v in views], [np.array(v["t"], float) for v in views],
                      [(model, cam.width, cam.height, tuple(params))] * len(views))
    write_scan(scan_file, scan_points(Path(capture), truth))
    scene = truth["scene"]
    if scene.get("targets"):
        from harness.targets.markers import true_bar_lengths
        from harness.targets.spec import parse_targets

        targets = parse_targets(scene["targets"], "targets")
        corners = {int(k): np.array(v) for k, v in truth["targets_corners_mm"].items()}
        exact = true_bar_lengths(targets, corners)
        doc = targets.__json__()
        doc["markers"] = [{"id": m["id"], "size_mm": m["size_mm"]} for m in doc["markers"]]
        for bar in doc["bars"]:
            bar["length_mm"] = round(float(bar.get("length_mm", exact[bar["name"]])), 9)
        atomic_write_text(targets_file,
                          f"# exact bar lengths of {capture.name} (angle step {truth['capture']['angle_step']:g})\n"
                          + yaml.safe_dump(doc, sort_keys=False))
    return out


def camera_prior(folder: Path) -> float | None:
    """A capture's focal length prior as a fraction of its width (photographs with EXIF), or
    None: none recorded, or one that is not a sane prior (:func:`~harness.subjects.photos.focal_prior_problem`)."""
    from harness.subjects.photos import focal_prior_problem

    try:
        data = json.loads((Path(folder) / PHOTOS_FILE).read_text())
        if not data.get("focal_px"):
            return None
        focal, width, height = float(data["focal_px"]), int(data["width"]), int(data["height"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return None if focal_prior_problem(focal, width, height) else focal / width


def photo_sources(folder: Path) -> dict[str, str]:
    """A photos capture's view names (``view_000.png`` ...) -> the photographs' own file names
    (how a truth model names them); empty for a render folder."""
    try:
        views = json.loads((Path(folder) / PHOTOS_FILE).read_text())["views"]
        return {v["name"]: Path(v["source"]).name for v in views}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def camera_prior_note(folder: Path) -> str:
    """Why a capture's photographs' EXIF focal length was not used as the prior ('' if it was,
    or if there was none)."""
    try:
        note = json.loads((Path(folder) / PHOTOS_FILE).read_text()).get("focal_note", "")
    except (OSError, ValueError, AttributeError):
        return ""
    return note if isinstance(note, str) else ""
