"""Benchmark of the dense stage (issue 14) at the paper's size: seconds per view against SIFT.

Runs one cell of the cuboid (``--texture``, default speckle) at ``--resolution`` (default the
paper's 2048 x 1536) and ``--angle`` degrees (default 18: 20 views, enough to register and a
third of the cost of 9 degrees; the per-view figures do not depend on the count), from cold, with
the dense stage on; then the dense stage again alone in a child process for its peak memory.

Prints, per view: SIFT extraction (the goal's yardstick), the dense stage's depth maps and
fusion, their sum against the goal (no more than 2 x extraction), and the dense child's peak
resident memory with the size of one depth map and of the window of maps it holds.

    .venv/bin/python benchmarks/dense.py [--resolution 2048 1536] [--angle 18] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness.engine.cell import run_cell  # noqa: E402
from harness.engine.results import prepare  # noqa: E402
from harness.options import DenseOptions  # noqa: E402
from harness.store.layout import Layout  # noqa: E402
from harness.sweep.parser import parse_sweep  # noqa: E402

CHILD = """
import json, resource, sys, time
from pathlib import Path
import pycolmap
from harness.pipeline import dense
from harness.options import DenseOptions
rec = pycolmap.Reconstruction(sys.argv[1])
t0 = time.perf_counter()
cloud = dense.sgbm_cloud(rec, Path(sys.argv[2]), DenseOptions(enabled=True))
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")]  # this process's own peak
peak = int(hwm[0].split()[1]) / 1024 if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"seconds": time.perf_counter() - t0, "points": len(cloud), "views": len(cloud.names),
                  "peak_rss_mb": peak}))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--resolution", type=int, nargs=2, default=(2048, 1536))
    ap.add_argument("--angle", type=float, default=18.0)
    ap.add_argument("--texture", default="speckle", choices=("speckle", "noise", "plain"))
    ap.add_argument("--keep", type=Path, help="work folder to keep (default: a temporary one, deleted)")
    args = ap.parse_args()
    w, h = args.resolution
    doc = {"name": "bench-dense", "scene": {"type": "cuboid", "size_mm": [60, 40, 30], "texture": args.texture},
           "capture": {"angle_step": args.angle, "resolution": [w, h], "spp": 16},
           "reconstruction": {"matcher": "sequential", "overlap": 3}, "dense": True, "seeds": [0]}
    sweep = parse_sweep(doc)
    root = args.keep or Path(tempfile.mkdtemp(prefix="harness-dense-bench-"))
    root.mkdir(parents=True, exist_ok=True)
    try:
        layout = Layout(root / "results", root / "cache")
        prepare(sweep, layout, overwrite=True)
        cell = sweep.cells[0]
        t0 = time.perf_counter()
        row = run_cell(cell, layout)
        wall = time.perf_counter() - t0
        if row["status"] != "ok":
            print(f"the cell failed in {row['failure_stage']}: {row['failure_reason']}")
            return 1
        n = int(row["registered"])
        proc = subprocess.run([sys.executable, "-c", CHILD, row["model_dir"],
                               str(layout.preprocessed_dir(_preprocess_key(cell)) / "images")],
                              capture_output=True, text=True, cwd=Path(__file__).resolve().parents[1])
        child = json.loads(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0 else None
        extract = row["seconds_extract"] / cell.config.capture.n_views
        depth = row["seconds_dense_depth"] / n
        fusion = row["seconds_dense_fusion"] / n
        total = row["seconds_dense"] / n
        map_mb = w * h * 4 / 2**20
        window = 2 * DenseOptions().window + 1
        print(f"dense stage at {w} x {h}, cuboid ({args.texture}), {cell.config.capture.n_views} views at "
              f"{args.angle:g} degrees, {n} registered; the whole cell {wall:.0f} s from cold")
        print("| per view | seconds | goal |")
        print("|---|---|---|")
        print(f"| SIFT extraction (1 thread) | {extract:.2f} | |")
        print(f"| dense: depth map (rectify, SGBM, filters) | {depth:.2f} | |")
        print(f"| dense: fusion | {fusion:.2f} | |")
        print(f"| dense: all (with writing dense.ply) | {total:.2f} | <= {2 * extract:.2f} (2 x extraction): "
              f"{'met' if total <= 2 * extract else 'NOT met'} ({total / extract:.2f} x) |")
        print(f"dense cloud: {int(row['dense_points'])} points; mean |%E| sparse {row['mean_abs_pct_error']:.3f} %, "
              f"dense {row['dense_mean_abs_pct_error']:.3f} %")
        if child:
            print(f"dense stage alone in a child process: {child['seconds']:.1f} s, peak resident memory "
                  f"{child['peak_rss_mb']:.0f} MB (one depth map {map_mb:.0f} MB; a window of {window} maps "
                  f"plus the ring's first {DenseOptions().window} held at once, never all {n})")
        else:
            print(f"the dense child failed: {proc.stderr[-500:]}")
        print(f"this process (rendering, SIFT, mapping and the dense stage): peak resident memory "
              f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    return 0


def _preprocess_key(cell) -> str:
    from harness.render.capture import preprocess_key

    return preprocess_key(cell.config)


if __name__ == "__main__":
    sys.exit(main())
