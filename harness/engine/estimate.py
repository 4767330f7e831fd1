"""How long a sweep will take, before it runs (``harness sweep --dry-run``).

Two costs dominate: rendering a view (with the sensor model) and reconstructing a cell (SIFT,
matching, mapping; the dense stage where it is on). Each is a rate, per view and megapixel,
taken from what this machine has recorded (every render task's log under ``results/*/logs``,
every results table's stage times under ``results/*/results.csv``), and, where it has recorded
nothing alike, from the reference machine's measurements below. The estimate counts only the
renders the cache does not hold yet, divides by ``--jobs``, and says where each rate came from.
"""

from __future__ import annotations

import functools
import json
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path

#: Render and sensor model of one 2048 x 1536 view in one process, seconds per megapixel, measured
#: on the reference machine (2 cores, no GPU): the paper rig's in a sweep of two processes on the
#: renderer issue 31 left: the cuboid's the median of the render logs committed in
#: docs/results/angle-trials-2048/logs (26.2 s a view; a test holds it to them), the dragonfly's
#: from docs/results/clahe-2048's run (40 views in 10 minutes: 30 s). The calibration sweep, on
#: the renderer before issue 31's last changes, had taken 35.9 and 55.5 s, and the estimates made
#: from those rates ran 1.5-1.9 times long. The clean rig's by `harness render` alone (issue 31:
#: 5.1 s and 8.9 s).
REFERENCE_RENDER_S_PER_MP = {("clean", "cuboid"): 5.1 / 3.146, ("clean", "dragonfly"): 8.9 / 3.146,
                             ("paper", "cuboid"): 26.2 / 3.146, ("paper", "dragonfly"): 30.0 / 3.146}
#: A cell (preprocessing, SIFT, matching, mapping, the dense stage where on, measurement), seconds
#: per view and megapixel: the median of docs/results/clahe-2048 (24 cells at 2048 x 1536 run two
#: at a time on the reference machine, so the two processes' contention is in it; a test holds it
#: to that table).
REFERENCE_CELL_S_PER_VIEW_MP = 1.32

#: Bytes per view-megapixel each stage leaves on disk, measured on the reference machine's
#: 2048 x 1536 paper-rig sweeps (the trial caches of docs/results/*-trials-2048: each stage
#: folder's bytes over the megapixels of the images in it, a hard-linked file counted once): a
#: render's radiance PNG and positions NPZ 4.6-4.7 MB (cuboid, dragonfly); a view after the
#: sensor model (its image and labels, linked into every capture holding it) 1.2; a preprocessed
#: image 1.1-1.3; its SIFT features and matches 0.2-0.4; the dense stage's entry 0.6; a cell's
#: results folder (database, model, logs) 0.5, and 0.1 more with the dense stage's cloud.
DISK_MB_PER_VIEW_MP = {"renders": 4.7, "captures": 1.2, "preprocessed": 1.3, "features": 0.4, "dense": 0.6,
                       "results": 0.5, "results dense": 0.1}

#: A results table read for its stage times is skipped beyond this size (read as bounded data).
MAX_TABLE_BYTES = 64 * 2**20
CELL_COLUMNS = ("status", "n_views", "image_width", "image_height", "seconds_cell")


def missing_renders(sweep, layout) -> dict[tuple[str, str, object], tuple[int, float]]:
    """The views each (rig, subject, samples per pixel) still has to render: those the cache
    does not hold, each once however many cells share it; and their megapixels."""
    from harness.render.capture import is_rendered, render_key, view_angles
    from harness.store.layout import render_file

    seen: dict[str, tuple[tuple, float, set]] = {}
    for cell in sweep.cells:
        c = cell.config
        if not is_rendered(c.scene):
            continue
        key = render_key(c.scene, c.capture)
        if key not in seen:
            w, h = c.capture.resolution
            seen[key] = ((c.rig, c.scene.type, getattr(c.capture, "spp", None)), w * h / 1e6, set())
        folder = layout.render_dir(key)
        seen[key][2].update(a for a in view_angles(c.capture) if not render_file(folder, a, ".npz").exists())
    out: dict[tuple, tuple[int, float]] = {}
    for group, mp, angles in seen.values():
        views, _ = out.get(group, (0, mp))
        out[group] = (views + len(angles), mp)
    return out


def render_record(config, views: int) -> dict:
    """What a render task's log says besides its seconds: enough to make a rate of it."""
    w, h = config.capture.resolution
    return {"views": views, "megapixels": w * h / 1e6, "rig": config.rig, "subject": config.scene.type,
            "spp": getattr(config.capture, "spp", None)}


@dataclass
class Rate:
    seconds_per_unit: float
    source: str


def render_rate(logs: list[dict], rig: str, subject: str, spp) -> Rate:
    """Seconds per view-megapixel of rendering ``subject`` on ``rig``: the median of this machine's
    render logs alike (same rig, subject and samples per pixel), else the reference's."""
    alike = [r["seconds"] / (r["views"] * r["megapixels"]) for r in logs
             if r.get("rig") == rig and r.get("subject") == subject and r.get("spp") == spp
             and r.get("views") and r.get("megapixels")]
    if alike:
        return Rate(statistics.median(alike), f"{len(alike)} render task(s) of {subject} on rig {rig} logged here")
    ref = REFERENCE_RENDER_S_PER_MP.get((rig, subject)) or REFERENCE_RENDER_S_PER_MP.get((rig, "dragonfly")) \
        or REFERENCE_RENDER_S_PER_MP[("paper", "dragonfly")]
    return Rate(ref, f"the reference machine's {rig}-rig renders (nothing alike logged here)")


def cell_rate(rows: list[dict], megapixels: float) -> Rate:
    """Seconds per view-megapixel of a cell with images of ``megapixels``: the median over this
    machine's results tables' successful cells of a like size (half to twice), else the reference's
    (small images cost more per megapixel: the fixed costs weigh more)."""
    rates = []
    for r in rows:
        try:
            mp = float(r["image_width"]) * float(r["image_height"]) / 1e6
            s, n = float(r["seconds_cell"]), float(r["n_views"])
        except (KeyError, TypeError, ValueError):
            continue
        if r.get("status") == "ok" and s > 0 and n > 0 and math.isfinite(s) and 0.5 <= mp / megapixels <= 2:
            rates.append(s / (n * mp))
    if rates:
        return Rate(statistics.median(rates), f"{len(rates)} cell(s) of a like image size in the results tables here")
    return Rate(REFERENCE_CELL_S_PER_VIEW_MP, "the reference machine's clahe sweep at 2048 x 1536")


def recorded(results_root: Path, most: int = 200) -> tuple[list[dict], list[dict]]:
    """Render logs and results-table rows found under ``results_root`` (its sweeps' folders),
    read as data; a file that is not what harness writes is skipped."""
    import io

    import pandas as pd

    from harness.errors import ConfigError
    from harness.userfiles import read_bounded

    logs, rows = [], []
    root = Path(results_root)
    if not root.is_dir():
        return logs, rows
    for f in sorted(root.glob("*/logs/render-*.json"))[:5000]:
        try:
            data = json.loads(read_bounded(f, 4096, "a render task's log"))
        except (ConfigError, ValueError):
            continue
        if isinstance(data, dict) and isinstance(data.get("seconds"), (int, float)):
            logs.append(data)
    for table in sorted(root.glob("*/results.csv"))[:most]:
        try:
            raw = read_bounded(table, MAX_TABLE_BYTES, "a results table")
            rows += pd.read_csv(io.BytesIO(raw), usecols=lambda c: c in CELL_COLUMNS).to_dict(orient="records")
        except (ConfigError, ValueError, pd.errors.ParserError):
            continue
    return logs, rows


@functools.lru_cache(maxsize=64)
def _photo_megapixels(folder: str) -> float | None:
    """Megapixels of the first photograph in ``folder`` (its header alone is read), None when
    there is none that opens."""
    from PIL import Image

    from harness.subjects.photos import photo_files

    try:
        with Image.open(photo_files(Path(folder))[0]) as im:
            w, h = im.size
    except Exception:  # noqa: BLE001 - an estimate falls back to the capture's resolution; the run checks them
        return None
    return w * h / 1e6


def source_megapixels(config) -> float:
    """Megapixels of a cell's images before preprocessing: the capture's resolution for a render,
    the photographs' own size for a folder of photographs."""
    from harness.render.capture import is_rendered

    w, h = config.capture.resolution
    if not is_rendered(config.scene):
        return _photo_megapixels(str(config.scene.images)) or w * h / 1e6
    return w * h / 1e6


def cell_megapixels(config) -> float:
    """Megapixels of a cell's images after its preprocessing (a resize scales them)."""
    return source_megapixels(config) * math.prod(float(s.kwargs().get("factor", 1.0)) ** 2
                                                 for s in config.preprocess if s.op == "resize")


@dataclass
class Estimate:
    seconds: float
    lines: list[str] = field(default_factory=list)


def estimate(sweep, missing_renders: dict[tuple[str, str, object], tuple[int, float]], jobs: int,
             logs: list[dict], rows: list[dict]) -> Estimate:
    """The run time of ``sweep`` on ``jobs`` processes: ``missing_renders`` maps (rig, subject,
    spp) to (views not in the cache, megapixels each)."""
    lines, render_s = [], 0.0
    for (rig, subject, spp), (views, mp) in missing_renders.items():
        if not views:
            continue
        rate = render_rate(logs, rig, subject, spp)
        render_s += views * mp * rate.seconds_per_unit
        lines.append(f"renders: {views} views of {subject} on rig {rig} at {rate.seconds_per_unit * mp:.1f} s each "
                     f"(from {rate.source})")
    cells_s, sources = 0.0, {}
    for cell in sweep.cells:
        c = cell.config
        mp = cell_megapixels(c)
        rate = cell_rate(rows, mp)
        cells_s += c.capture.n_views * mp * rate.seconds_per_unit
        sources[rate.source] = sources.get(rate.source, 0) + 1
    lines.append(f"cells: {len(sweep.cells)}, {cells_s / max(1, len(sweep.cells)):.0f} s each on average (rates from "
                 + "; ".join(f"{src}: {n} cells" for src, n in sources.items()) + ")")
    total = (render_s + cells_s) / max(1, jobs)
    lines.append(f"on {jobs} process(es); features and matches the cache already holds, and cells already "
                 f"recorded, are not subtracted (a rerun is faster)")
    return Estimate(total, lines)


def disk_need(sweep, layout, missing_renders: dict[tuple, tuple[int, float]]) -> dict[str, float]:
    """Bytes the sweep will add, by where they go (``renders``, ``captures``, ``preprocessed``,
    ``features``, ``dense`` in the cache; ``results``): :data:`DISK_MB_PER_VIEW_MP` times the
    view-megapixels of what is not there yet: the renders in ``missing_renders``, the views after
    the sensor model and the preprocessed sets the cache has not sealed, and the cells with no record in the results
    folder (their features and dense entries counted with them: the cache may hold some)."""
    from harness.render.capture import capture_key, is_rendered, preprocess_key, sensor_view_keys
    from harness.store.integrity import is_complete

    mb = DISK_MB_PER_VIEW_MP
    need = dict.fromkeys(("renders", "captures", "preprocessed", "features", "dense", "results"), 0.0)
    need["renders"] = sum(views * mp for views, mp in missing_renders.values()) * mb["renders"]
    captures, views, sets = set(), set(), set()
    for cell in sweep.cells:
        c = cell.config
        key = capture_key(c.scene, c.capture, c.seed)
        if key not in captures and not is_complete(layout.capture_dir(key)):
            if is_rendered(c.scene):  # a view after the sensor is stored once, linked into each capture
                new = set(sensor_view_keys(c.scene, c.capture, c.seed)) - views
                views |= new
                n = sum(1 for v in new if not (layout.cache / "views" / v / "entry.json").is_file())
            else:
                n = c.capture.n_views
            need["captures"] += n * source_megapixels(c) * mb["captures"]
        captures.add(key)
        out_mp = c.capture.n_views * cell_megapixels(c)
        pkey = preprocess_key(c)
        if pkey not in sets and not is_complete(layout.preprocessed_dir(pkey)):
            need["preprocessed"] += out_mp * mb["preprocessed"]
        sets.add(pkey)
        if (layout.cell_dir(cell.cell_id) / "record.json").is_file():
            continue
        dense = bool(c.dense.enabled)
        need["features"] += out_mp * mb["features"]
        need["dense"] += out_mp * mb["dense"] * dense
        need["results"] += out_mp * (mb["results"] + mb["results dense"] * dense)
    return {k: v * 1e6 for k, v in need.items()}


def _existing(path: Path) -> Path:
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def disk_lines(need: dict[str, float], layout) -> tuple[list[str], bool]:
    """What ``harness sweep --dry-run`` says of ``need`` (:func:`disk_need`) against the free
    space of the cache's and the results folder's file systems (one, when they share it), and
    whether it fits."""
    import shutil

    gb = 1e9
    cache = sum(v for k, v in need.items() if k != "results")
    parts = ", ".join(f"{k} {v / gb:.1f}" for k, v in need.items() if k != "results" and v >= 0.05 * gb)
    lines = [f"disk: about {(cache + need['results']) / gb:.1f} GB more: the cache {cache / gb:.1f} GB"
             + (f" ({parts})" if parts else "") + f", the results {need['results'] / gb:.1f} GB "
             "(per view-megapixel as measured on the reference machine's 2048 x 1536 sweeps)"]
    folders: dict[int, list] = {}  # file system -> [where, bytes needed there]
    for where, n in ((layout.cache, cache), (layout.results, need["results"])):
        at = _existing(where)
        folders.setdefault(at.stat().st_dev, [at, 0.0])[1] += n
    fits = True
    for at, n in folders.values():
        free = shutil.disk_usage(at).free
        short = free < n
        fits = fits and not short
        lines.append(f"free: {free / gb:.1f} GB at {at}" + (f"; SHORT by about {(n - free) / gb:.1f} GB: free space "
                     "or give --cache / --out on another disk (a full disk stops the sweep; a rerun resumes)"
                     if short else ""))
    return lines, fits
