"""What the HTML report's 3D view draws of a cell: its sparse (and dense) points, its cameras as
frusta, the true cameras (and the scan) where the truth is known, and links to its images.

Where a truth is known (a render's ``gt_model``, a photograph set's ``scene.truth``) the cell's
model is drawn in the truth's frame, in mm, after the same least-squares similarity of camera
centres the pose columns are read after; the true cameras are then drawn where they truly are,
so a misplaced camera shows as a gap between its frustum and its true centre. Without a truth
the model's own frame is drawn.

Only a results folder's own files are read (the cell's model, the capture it names, the truth
its resolved configuration names), with the readers the measurement uses; nothing is imported.
"""

from __future__ import annotations

import functools
import json
import math
import os
from pathlib import Path

import numpy as np

from harness.errors import Status

#: Points drawn per cell and per cloud (every k-th by point id: the same points on every run).
MAX_POINTS = 2500
#: Views a render's true surface is drawn from (evenly spaced round the ring): enough to cover
#: what the ring sees for a drawing of MAX_POINTS points, and a cost that does not grow with the
#: views (the positions of all 120 views of a 3-degree ring took minutes a cell).
SURFACE_VIEWS = 12


def subsample(n: int, most: int = MAX_POINTS) -> np.ndarray:
    """Indices of at most ``most`` of ``n`` items, evenly spaced and the same every time."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, most).round().astype(int))


def frustum(R: np.ndarray, C: np.ndarray, size: tuple[int, int], f: float, c: tuple[float, float],
            depth: float) -> np.ndarray:
    """A camera's frustum as 5 points: its centre and the image corners at ``depth`` along the
    optical axis (``R`` world-to-camera rotation, ``C`` centre, ``f`` focal length in pixels,
    ``c`` principal point)."""
    w, h = size
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    rays = np.column_stack([(corners[:, 0] - c[0]) / f, (corners[:, 1] - c[1]) / f, np.ones(4)]) * depth
    return np.vstack([C, C + rays @ R])


def frustum_lines(apex_and_corners: list[np.ndarray]) -> np.ndarray:
    """Line segments of frusta (apex to each corner, then the image rectangle), as one polyline
    with NaN rows between the pieces (what a 3D line trace draws as gaps)."""
    gap = np.full((1, 3), np.nan)
    pieces = []
    for p in apex_and_corners:
        a, k = p[0], p[1:]
        for corner in k:
            pieces += [a[None], corner[None], gap]
        pieces += [k, k[:1], gap]
    return np.vstack(pieces) if pieces else np.zeros((0, 3))


def _round(a: np.ndarray, digits: int = 3) -> list:
    return [[None if not math.isfinite(v) else round(float(v), digits) for v in col] for col in np.asarray(a).T]


def _hex(rgb: np.ndarray) -> list[str]:
    return ["#%02x%02x%02x" % tuple(int(c) for c in px) for px in np.asarray(rgb, int)]


def _resolve(path: str, base: Path) -> Path:
    """A path the table recorded (relative to where the sweep ran): a model inside this results
    folder's ``cells/`` wherever the folder now is; else as recorded, from here or from a folder
    above ``base``."""
    p = Path(path)
    if "cells" in p.parts and (base / Path(*p.parts[p.parts.index("cells"):])).exists():
        return base / Path(*p.parts[p.parts.index("cells"):])
    if p.is_absolute() or p.exists():
        return p
    for above in Path(base).resolve().parents:
        if (above / p).exists():
            return above / p
    return p


def _truth(render_dir: Path, config: dict):
    """The truth cameras of a cell and how its model's images are named there, or Nones."""
    from harness.render.capture import photo_sources
    from harness.truth.cameras import read_truth

    truth = (config.get("scene") or {}).get("truth") or {}
    try:
        if isinstance(truth.get("model"), str):
            return read_truth(Path(truth["model"]), truth.get("units", "m")), photo_sources(render_dir), truth
        if (render_dir / "gt_model").is_dir():
            return read_truth(render_dir / "gt_model", "mm"), {}, {}
    except Exception:  # noqa: BLE001 - a truth that cannot be read is drawn without, never a failed report
        pass
    return None, {}, {}


def _alignment(images, Cs: np.ndarray, truth, names: dict):
    """The similarity of the model's camera centres to the truth's (None: no truth, or fewer
    than 3 of the model's images in it)."""
    from harness.truth.accuracy import align_centres

    if truth is None:
        return None
    index = truth.index()
    matched = [(k, index[names.get(im.name, im.name)]) for k, im in enumerate(images)
               if names.get(im.name, im.name) in index]
    if len(matched) < 3:
        return None
    try:
        return align_centres(Cs[[m[0] for m in matched]], truth.centres[[m[1] for m in matched]])[0]
    except ValueError:
        return None


def cell_view(row: dict, config: dict, base: Path, page_dir: Path, most: int = MAX_POINTS) -> dict | None:
    """The 3D view's data of one cell (plain JSON), or None where it has no model to draw.
    ``base``: the folder the table's relative paths start from; ``page_dir``: where the page
    is, for the image links."""
    from harness.store.colmap import load_model

    if row.get("status") != Status.OK or not isinstance(row.get("model_dir"), str):
        return None
    model_dir = _resolve(row["model_dir"], base)
    try:
        rec = load_model(model_dir)
    except Exception:  # noqa: BLE001 - a missing or unreadable model: the cell has no view
        return None
    ids = sorted(rec.points3D)
    pick = subsample(len(ids), most)
    xyz = np.array([rec.points3D[ids[i]].xyz for i in pick]).reshape(-1, 3)
    rgb = np.array([rec.points3D[ids[i]].color for i in pick]).reshape(-1, 3)
    images = sorted((im for im in rec.images.values() if im.has_pose), key=lambda im: im.name)
    Rs = [np.asarray(im.cam_from_world().rotation.matrix(), float) for im in images]
    Cs = np.array([-R.T @ np.asarray(im.cam_from_world().translation, float) for R, im in zip(Rs, images)]).reshape(-1, 3)
    render_dir = _resolve(str(row.get("render_dir", "")), base)
    truth, names, truth_cfg = _truth(render_dir, config)
    view = {"cell_id": row["cell_id"], "frame": "the model's own frame (no truth known)", "points": len(ids),
            "truth_centres": None, "scan": None, "scan_name": None, "dense": None}
    sim = _alignment(images, Cs, truth, names)
    mm = 1.0
    if sim is not None:
        mm = truth.mm_per_unit
        view["frame"] = "the truth's frame, in mm (the model aligned by a similarity of camera centres)"
        view["truth_centres"] = _round(truth.centres * mm)
        if isinstance(truth_cfg.get("cloud"), str):
            view["scan"], view["scan_name"] = _scan(Path(truth_cfg["cloud"]), mm, most), "scan (truth)"
        elif (render_dir / "ground_truth.json").is_file():
            view["scan"], view["scan_name"] = _render_surface(str(render_dir), most), "true surface (render)"

    def to_frame(X):
        X = np.asarray(X, float).reshape(-1, 3)
        return (sim.s * X @ sim.R.T + sim.t) * mm if sim is not None else X

    spread = np.median(np.linalg.norm(Cs - np.median(xyz, 0), axis=1)) if len(Cs) and len(xyz) else 1.0
    frusta = []
    for R, C, im in zip(Rs, Cs, images):
        cam = rec.cameras[im.camera_id]
        f = float(cam.params[0])
        frusta.append(frustum(R, C, (cam.width, cam.height), f, (cam.width / 2, cam.height / 2), 0.12 * spread))
    view["xyz"], view["rgb"] = _round(to_frame(xyz)), _hex(rgb)
    view["frusta"] = _round(to_frame(frustum_lines(frusta)))
    view["cameras"] = len(images)
    dense = model_dir.parent.parent / "dense.ply"
    if dense.is_file():
        view["dense"] = _dense(dense, to_frame, most)
    view["images"] = [[im.name, _link(render_dir / "images" / im.name, page_dir)] for im in images]
    return view


def _link(path: Path, page_dir: Path) -> str:
    try:
        return Path(os.path.relpath(path.resolve(), page_dir.resolve())).as_posix()
    except ValueError:  # another drive
        return path.resolve().as_uri()


def _scan(path: Path, mm: float, most: int) -> list | None:
    from harness.store.ply import read_ply

    try:
        cloud = read_ply(path)
    except Exception:  # noqa: BLE001 - an unreadable scan is left out of the view
        return None
    return _round(cloud.xyz[subsample(len(cloud.xyz), most)] * mm)


@functools.lru_cache(maxsize=8)
def _render_surface(render_dir: str, most: int) -> list | None:
    """The subject's true visible surface in a render (its per-pixel positions, one point per
    millimetre cube; :func:`harness.render.capture.scan_points`) as seen from at most
    SURFACE_VIEWS of its views, once per capture."""
    from harness.render.capture import scan_points
    from harness.render.folder import load_truth

    try:
        truth = load_truth(Path(render_dir), verify=False)
        views = truth["views"]
        truth = dict(truth, views=[views[i] for i in subsample(len(views), SURFACE_VIEWS)])
        points = scan_points(Path(render_dir), truth, voxel_mm=1.0)
    except Exception:  # noqa: BLE001 - a render folder that cannot be read is drawn without its surface
        return None
    return _round(points[subsample(len(points), most)]) if len(points) else None


def _dense(path: Path, to_frame, most: int) -> dict | None:
    from harness.store.ply import read_ply

    try:
        cloud = read_ply(path)
    except Exception:  # noqa: BLE001
        return None
    k = subsample(len(cloud.xyz), most)
    return {"xyz": _round(to_frame(cloud.xyz[k])), "rgb": _hex(cloud.rgb[k])}


def cell_views(table, resolved: Path, base: Path, page_dir: Path) -> list[dict]:
    """Every drawable cell's view, in table order."""
    from harness.errors import ConfigError
    from harness.userfiles import read_bounded

    configs = {}
    try:
        data = json.loads(read_bounded(resolved, what="a sweep's resolved configuration")) if resolved.exists() else {}
        configs = {c["cell_id"]: c.get("config", {}) for c in data.get("cells", []) if isinstance(c, dict)}
    except (ConfigError, ValueError, KeyError, TypeError, AttributeError):
        configs = {}
    out = []
    for row in table.to_dict(orient="records"):
        v = cell_view(row, configs.get(row.get("cell_id"), {}), base, page_dir)
        if v is not None:
            out.append(v)
    return out
