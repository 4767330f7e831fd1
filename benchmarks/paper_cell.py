"""Stage profile of one cell at the paper's size (issue 12): where the time, memory and disk go.

For each subject (default: the cuboid and the dragonfly of ``scenes/``) and rig (default: the
clean rig, then the paper rig, ``rigs/``), one cell at
``--resolution`` (default the paper's 2048 x 1536), ``--angle`` degrees (default 9: 40 views) and
16 spp is run from cold, alone, in its own child process with its own empty cache, and timed
stage by stage:

- rendering: scene loading, the radiance passes (one per sample) and the ground-truth passes
  (positions, labels), and writing the render's files;
- the sensor model, and writing the capture's files (images, labels, ground truth);
- preprocessing, SIFT extraction, matching, mapping, measurement (the cell's own columns).

Prints one table per subject with each stage's seconds (total and per view) against its goal,
the child's peak resident memory (its own VmHWM), and the bytes its cache holds per view. A
``--views N`` run renders only ``N`` views of the ring (a quick look at the per-view stages; it
does not reconstruct). Timings depend on the machine; run it on an idle one:

    .venv/bin/python benchmarks/paper_cell.py [--subjects cuboid dragonfly] [--resolution 2048 1536]
                                              [--angle 9] [--views N] [--rigs clean paper] [--dense]
                                              [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SCENES = {"cuboid": "scenes/cuboid-paper.yaml", "dragonfly": "scenes/dragonfly-paper.yaml"}
#: Per-view goals in seconds at 2048 x 1536 (issue 12); the dragonfly's render may take twice
#: the cuboid's.
RENDER_GOAL, SENSOR_GOAL = 2.5, 0.5
#: Cache goal per view, ground truth included, in MB.
CACHE_GOAL_MB = 8.0

# The child: one cell (or only its renders and capture with --views) with every stage timed.
CHILD = r"""
import json, sys, time
from collections import defaultdict
from pathlib import Path

import harness  # before numpy: it pins OpenBLAS, which numpy loads a copy of
import numpy as np

import harness.render.capture as capture
import harness.store.integrity as integrity
import harness.render.rig as rig
from harness.engine.cell import run_cell
from harness.sweep.parser import parse_sweep
from harness.store.layout import Layout
from harness.engine.results import prepare

doc, root, views = json.loads(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
seconds = defaultdict(float)
calls = defaultdict(int)


def timed(owner, name, label):
    f = getattr(owner, name)

    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            seconds[label] += time.perf_counter() - t
            calls[label] += 1
    setattr(owner, name, wrapper)


# Wrapped at the level every version of the code has, so a run against an older checkout
# profiles the same way: whatever is not a named part of a stage is its encoding and writing.
timed(rig.Renderer, "__init__", "render: building the scene")
timed(rig.View, "load", "render: scene loading")
timed(rig.Renderer, "radiance", "render: radiance passes")
timed(rig.Renderer, "positions", "render: ground-truth passes")
timed(rig.Renderer, "labelled", "render: ground-truth passes")
timed(capture, "render_views", "render: all")
timed(capture, "load_render", "capture: reading renders")
timed(capture, "sensor", "capture: sensor model")
timed(capture, "write_gt_model", "capture: ground-truth model")
timed(capture, "_make_capture", "capture: all")

sweep = parse_sweep(doc, "benchmark")
cell = sweep.cells[0]
layout = Layout(root / "results", root / "cache")
prepare(sweep, layout, overwrite=True)
t0 = time.perf_counter()
if views:  # the renders and capture of `views` views around the ring; no reconstruction
    made = capture.make_capture(layout, cell.config.scene, cell.config.capture, cell.config.seed)
    row = {"status": "capture only", "n_views": made.n_views}
else:
    row = run_cell(cell, layout)
wall = time.perf_counter() - t0
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM")]


seen = set()


def size(folder):  # bytes on disk under folder, each file once however many links it has
    total = 0
    for f in sorted(Path(folder).rglob("*")):
        st = f.stat()
        if f.is_file() and (st.st_dev, st.st_ino) not in seen:
            seen.add((st.st_dev, st.st_ino))
            total += st.st_size
    return total


# Renders first: a capture's links to a render's files count with the render.
kinds = sorted((k for k in (root / "cache").iterdir() if k.is_dir() and k.name != "locks"),
               key=lambda k: k.name != "renders")
cache = {kind.name: size(kind) for kind in kinds}
keep = ("status", "failure_stage", "failure_reason", "n_views", "registered", "mean_abs_pct_error",
        "first3_pct_inliers", "mitsuba_variant", "drjit_llvm_target", "extract_device", "image_width")
parts = [k for k in seconds if k.startswith("render: ") and k != "render: all"]
seconds["render: encoding and writing"] = seconds["render: all"] - sum(seconds[k] for k in parts)
seconds["capture: all"] -= seconds["render: all"]  # the capture renders what it lacks first
parts = [k for k in seconds if k.startswith("capture: ") and k != "capture: all"]
seconds["capture: encoding and writing"] = seconds["capture: all"] - sum(seconds[k] for k in parts)
from harness.render.variant import choose_variant
row.setdefault("mitsuba_variant", choose_variant())
try:  # what the code paths actually were (older versions of harness name it differently)
    from harness.machine import render_code
    row.setdefault("drjit_llvm_target", render_code(row["mitsuba_variant"]).partition(":")[2])
except ImportError:
    try:
        from harness.machine import llvm_target
        row.setdefault("drjit_llvm_target", llvm_target())
    except ImportError:
        row.setdefault("drjit_llvm_target", "host (not pinned)")
out = {"wall": wall, "seconds": seconds, "calls": calls, "cache_bytes": cache,
       "peak_rss_mb": int(hwm[0].split()[1]) / 1024 if hwm else None,
       "row": {k: (v if isinstance(v, (int, float, str)) or v is None else str(v)) for k, v in row.items()
               if k in keep or k.startswith("seconds_")}}
print("BENCH " + json.dumps(out, default=float))
"""


def sweep_doc(subject: str, width: int, height: int, angle: float, views: int = 0, rig: str = "clean",
              dense: bool = False) -> dict:
    """One cell of ``subject`` on ``rig``; with ``views``, as many views evenly around the ring
    instead."""
    angle = 360.0 / views if views else angle
    return {"name": f"bench-{subject}", "scene": SCENES[subject], "rig": rig,
            "capture": {"angle_step": angle, "resolution": [width, height], "spp": 16, "noise": 0.01},
            "reconstruction": {"matcher": "sequential", "overlap": 3}, "seeds": [0],
            **({"dense": True} if dense else {})}


def profile(subject: str, args, root: Path, rig: str = "clean") -> dict | None:
    doc = sweep_doc(subject, *args.resolution, args.angle, args.views, rig, args.dense)
    work = root / f"{rig}-{subject}"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(doc), str(work), str(args.views or 0)],
                          capture_output=True, text=True, cwd=ROOT)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("BENCH ")]
    if proc.returncode != 0 or not lines:
        print(f"{subject}: the child failed (exit {proc.returncode}): {proc.stderr[-1500:]}")
        return None
    return json.loads(lines[-1][6:])


def report(subject: str, r: dict, args, rig: str = "clean") -> None:
    row, s = r["row"], r["seconds"]
    n = views_rendered = int(row.get("n_views") or 0)
    w, h = args.resolution
    angle = 360.0 / args.views if args.views else args.angle
    print(f"\n{subject} on the {rig} rig: {n} views at {angle:g} degrees, {w} x {h}, 16 spp; {row.get('status')}"
          + (f", {row.get('registered')} registered, mean |%E| {row.get('mean_abs_pct_error')}"
             if not args.views else "")
          + f"; {r['wall']:.0f} s from cold; Mitsuba {row.get('mitsuba_variant', '?')} "
            f"{row.get('drjit_llvm_target', '')}")
    print("| stage | seconds | per view | goal per view |")
    print("|---|---|---|---|")

    def line(name, total, goal=""):
        print(f"| {name} | {total:.1f} | {total / max(1, views_rendered):.2f} | {goal} |")

    render_total = s.get("render: all", 0.0)
    render_goal = RENDER_GOAL * (2 if subject == "dragonfly" else 1)
    for k in ("render: building the scene", "render: scene loading", "render: radiance passes",
              "render: ground-truth passes", "render: encoding and writing"):
        line(k, s.get(k, 0.0))
    per = render_total / max(1, views_rendered)
    line("render: all", render_total, f"<= {render_goal:g}: {'met' if per <= render_goal else 'NOT met'}")
    sensor_total = s.get("capture: all", 0.0)
    for k in ("capture: reading renders", "capture: sensor model", "capture: ground-truth model",
              "capture: encoding and writing"):
        line(k, s.get(k, 0.0))
    per = sensor_total / max(1, views_rendered)
    line("capture: all (sensor model, reading and writing)", sensor_total,
         f"<= {SENSOR_GOAL:g}: {'met' if per <= SENSOR_GOAL else 'NOT met'}")
    for stage in ("preprocess", "extract", "match", "map", "dense", "measure"):
        if f"seconds_{stage}" in row:
            line({"extract": "SIFT extraction (1 thread)", "match": "matching and verification",
                  "map": "incremental mapping"}.get(stage, stage), float(row[f"seconds_{stage}"]))
    if "seconds_cell" in row:
        line("the whole cell", float(row["seconds_cell"]))
    cache = r["cache_bytes"]
    mb = {k: v / 1e6 / max(1, views_rendered) for k, v in cache.items()}
    per_view = mb.get("renders", 0) + mb.get("captures", 0)
    print(f"cache per view: renders {mb.get('renders', 0):.1f} MB, captures {mb.get('captures', 0):.1f} MB "
          f"(renders + captures {per_view:.1f} MB, goal <= {CACHE_GOAL_MB:g}: "
          f"{'met' if per_view <= CACHE_GOAL_MB else 'NOT met'}); "
          + ", ".join(f"{k} {v:.2f} MB" for k, v in sorted(mb.items()) if k not in ("renders", "captures")))
    print(f"peak resident memory of the cell's process: {r['peak_rss_mb']:.0f} MB")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--subjects", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--resolution", type=int, nargs=2, default=(2048, 1536))
    ap.add_argument("--angle", type=float, default=9.0)
    ap.add_argument("--views", type=int, default=0, help="render and capture only this many views (no SfM)")
    ap.add_argument("--rigs", nargs="+", default=["clean", "paper"], choices=["clean", "paper"],
                    help="each subject is profiled on each rig, one after the other (default both)")
    ap.add_argument("--dense", action="store_true", help="run the dense stage too (as the calibration sweep does)")
    ap.add_argument("--keep", type=Path, help="work folder to keep (default: a temporary one, deleted)")
    args = ap.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="harness-paper-cell-"))
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    failed = 0
    try:
        for subject in args.subjects:
            for rig in args.rigs:
                r = profile(subject, args, root, rig)
                if r is None:
                    failed += 1
                    continue
                report(subject, r, args, rig)
                (root / f"{rig}-{subject}.json").write_text(json.dumps(r, indent=1))
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    print(f"\nbenchmark wall time {time.perf_counter() - t0:.0f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
