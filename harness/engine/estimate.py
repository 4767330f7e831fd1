"""How long a sweep will take, before it runs (``harness sweep --dry-run``).

Two costs dominate: rendering a view (with the sensor model) and reconstructing a cell (SIFT,
matching, mapping; the dense stage where it is on). Each is a rate, per view and megapixel,
taken from what this machine has recorded (every render task's log under ``results/*/logs``,
every results table's stage times under ``results/*/results.csv``), and, where it has recorded
nothing alike, from the reference machine's measurements below. The estimate counts only the
renders the cache does not hold yet, divides by ``--jobs``, and says where each rate came from.
"""

from __future__ import annotations

import json
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path

#: Render and sensor model of one 2048 x 1536 view in one process, seconds per megapixel, measured
#: on the reference machine (2 cores, no GPU): the paper rig's in a sweep of two processes
#: (the calibration sweep's renders, issue 31: 35.9 s a cuboid view, 55.5 s a dragonfly view; 109
#: and 225 s before every light shared one render), the clean rig's by `harness render` alone
#: (issue 31: 5.1 s and 8.9 s).
REFERENCE_RENDER_S_PER_MP = {("clean", "cuboid"): 5.1 / 3.146, ("clean", "dragonfly"): 8.9 / 3.146,
                             ("paper", "cuboid"): 35.9 / 3.146, ("paper", "dragonfly"): 55.5 / 3.146}
#: A cell (preprocessing, SIFT, matching, mapping, the dense stage where on, measurement), seconds
#: per view and megapixel: the median of docs/results/clahe-2048 (24 cells at 2048 x 1536 run two
#: at a time on the reference machine, so the two processes' contention is in it).
REFERENCE_CELL_S_PER_VIEW_MP = 3.9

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
        w, h = c.capture.resolution
        factor = math.prod(float(s.kwargs().get("factor", 1.0)) ** 2 for s in c.preprocess if s.op == "resize")
        mp = w * h / 1e6 * factor
        rate = cell_rate(rows, mp)
        cells_s += c.capture.n_views * mp * rate.seconds_per_unit
        sources[rate.source] = sources.get(rate.source, 0) + 1
    lines.append(f"cells: {len(sweep.cells)}, {cells_s / max(1, len(sweep.cells)):.0f} s each on average (rates from "
                 + "; ".join(f"{src}: {n} cells" for src, n in sources.items()) + ")")
    total = (render_s + cells_s) / max(1, jobs)
    lines.append(f"on {jobs} process(es); features and matches the cache already holds, and cells already "
                 f"recorded, are not subtracted (a rerun is faster)")
    return Estimate(total, lines)
