"""Reading a render folder: a view's image and camera, its ground-truth positions and
``ground_truth.json``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np

from harness.errors import CacheCorrupt, ConfigError
from harness.geometry import Camera
from harness.render import groundtruth
from harness.render.sensor import RADIANCE_SCALE, _distortion_maps
from harness.store.integrity import load_npz, verify_manifest
from harness.store.layout import render_file


def load_render(folder: Path, angle: float) -> tuple[np.ndarray, dict]:
    """``(radiance float32, ground truth)`` of one rendered angle, the ground truth being the
    render's verified archive (``labels`` and the encoded positions, see
    :func:`load_positions`); CacheCorrupt unless whole."""
    npz, png = render_file(folder, angle, ".npz"), render_file(folder, angle, ".png")
    try:
        z = load_npz(npz)
        data = png.read_bytes()
    except FileNotFoundError as exc:
        raise CacheCorrupt(exc.filename, "missing") from None
    if hashlib.sha256(data).hexdigest() != str(z.get("png_sha256")):
        raise CacheCorrupt(png, "checksum mismatch with its npz")
    code = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if code is None or "depth_planes" not in z or "labels" not in z:
        raise CacheCorrupt(png, "cannot be decoded")
    return code[..., ::-1].astype(np.float32) / RADIANCE_SCALE, z


def positions_file(folder: Path, name: str) -> Path:
    """A render folder's ground-truth positions file of view ``name``."""
    return Path(folder) / "positions" / name.replace(".png", ".npz")


def load_positions(folder: Path, name: str, cam: Camera) -> np.ndarray:
    """``(H, W, 3) float32`` object-frame position (mm; 0 = nothing hit) at every pixel of view
    ``name`` of render folder ``folder`` whose camera is ``cam``: the render's pinhole positions
    decoded and, where ``cam`` has distortion, carried to the distorted pixels as the capture's
    images and labels were. Folders of earlier versions, which stored the positions themselves,
    are read as they are."""
    with np.load(positions_file(folder, name), allow_pickle=False) as z:
        if "position" in z.files:
            return z["position"]
        position = groundtruth.decode(z)
    if cam.distorted:
        position = cv2.remap(position, *_distortion_maps(cam), cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                             borderValue=0)
    return position


def load_truth(folder: Path, verify: bool = True) -> dict:
    """A render folder's ``ground_truth.json``; ConfigError when it is not one or is damaged
    (``verify=False`` skips the checksums, for a folder the caller has just verified)."""
    folder = Path(folder)
    path = folder / "ground_truth.json"
    if not path.is_file():
        raise ConfigError([f"{folder}: not a render folder (no ground_truth.json)"])
    # A render folder is whole only with its manifest: one without it is damaged (or was never
    # finished), never a reason to skip the check.
    problems = verify_manifest(folder) if verify else []
    if problems:
        raise ConfigError([f"{folder}: damaged render folder: {'; '.join(problems[:3])}"])
    try:
        truth = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError([f"{path}: not valid JSON ({exc})"]) from None
    missing = [k for k in ("camera", "views", "lengths_mm", "scene") if not isinstance(truth, dict) or k not in truth]
    if missing:
        raise ConfigError([f"{path}: not a harness ground truth (missing {', '.join(missing)})"])
    return truth
