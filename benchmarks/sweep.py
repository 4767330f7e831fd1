"""Benchmark of the sweep machinery (issue 5) on a fixed 8-step angle sweep.

Runs the same sweep (cuboid, 3 to 24 degrees in 3-degree steps, one seed, ``--resolution``,
default 480 x 360) four ways, each into fresh folders under a temporary directory:

1. cached, 1 job: the reference; per-stage seconds, unique work against wall time;
2. naive: every cell from scratch in its own empty cache (renders, sensor model, SIFT,
   matching and mapping per cell), the pipeline without this harness's stage cache;
3. cached, 2 jobs: throughput against 1 job;
4. a rerun of (1) once finished: it should do no work.

Prints every figure with its goal. Timings depend on the machine; run it on an idle one:

    .venv/bin/python benchmarks/sweep.py [--resolution 480 360] [--angles 3 6 ...] [--keep DIR]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

import harness  # noqa: E402,F401  (before numpy: it pins OpenBLAS, which numpy loads a copy of)
from harness.engine.cell import run_cell  # noqa: E402
from harness.engine.results import prepare  # noqa: E402
from harness.engine.schedule import Options, run_sweep  # noqa: E402
from harness.store.layout import Layout  # noqa: E402
from harness.sweep.parser import parse_sweep  # noqa: E402

STAGES = ("render", "capture", "preprocess", "extract", "match", "map", "measure")


ANGLES = (3, 6, 9, 12, 15, 18, 21, 24)


def sweep_doc(width: int, height: int, angles=ANGLES) -> dict:
    return {"name": "bench", "scene": {"type": "cuboid", "size_mm": [60, 40, 30], "texture_seed": 0},
            "capture": {"angle_step": list(angles), "resolution": [width, height],
                        "spp": 8, "noise": 0.01},
            "reconstruction": {"matcher": "sequential", "overlap": 3}, "seeds": [0]}


def stage_seconds(table: pd.DataFrame) -> dict:
    return {s: float(table.get(f"seconds_{s}", pd.Series(dtype=float)).fillna(0).sum()) for s in STAGES}


def naive(sweep, root: Path) -> tuple[float, pd.DataFrame]:
    """Every cell alone: its own empty cache, features and matches recomputed."""
    rows = []
    t0 = time.perf_counter()
    for i, cell in enumerate(sweep.cells):
        layout = Layout(root / "naive", root / f"naive-cache-{i}")
        prepare(sweep, layout, overwrite=True)
        rows.append(run_cell(cell, layout, cache=False))
        shutil.rmtree(root / f"naive-cache-{i}", ignore_errors=True)
    return time.perf_counter() - t0, pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, nargs=2, default=(480, 360))
    ap.add_argument("--angles", type=float, nargs="+", default=ANGLES,
                    help="angle steps (default the 8-step sweep; the smoke test runs one)")
    ap.add_argument("--keep", type=Path, help="work here and keep the folders (default: a temp dir)")
    args = ap.parse_args()
    sweep = parse_sweep(sweep_doc(*args.resolution, args.angles), "benchmark")
    root = args.keep or Path(tempfile.mkdtemp(prefix="harness-bench-"))
    root.mkdir(parents=True, exist_ok=True)
    print(f"{len(args.angles)}-step angle sweep, {len(sweep.cells)} cells at {args.resolution[0]}x{args.resolution[1]}, "
          f"views {[c.config.capture.n_views for c in sweep.cells]}; work in {root}")

    serial = Layout(root / "serial", root / "serial-cache")
    t0 = time.perf_counter()
    out1 = run_sweep(sweep, serial, Options(progress=False))
    wall1 = time.perf_counter() - t0
    t1 = out1.table
    unique = sum(out1.task_seconds.values())
    per_stage = stage_seconds(t1)
    print("\n1. cached, 1 job")
    print(f"   wall {wall1:.1f} s; unique stage work {unique:.1f} s "
          f"(render tasks {out1.task_seconds.get('render', 0):.1f}, capture tasks "
          f"{out1.task_seconds.get('capture', 0):.1f}, cells {out1.task_seconds.get('cell', 0):.1f})")
    print(f"   wall / unique work = {wall1 / unique:.3f}  (goal <= 1.05)")
    print("   seconds per stage inside the cells: " + ", ".join(f"{k} {v:.1f}" for k, v in per_stage.items()
                                                           if k not in ("render", "capture")))
    print(f"   images extracted {int(t1['images_extracted'].sum())} of {int(t1['n_views'].sum())}; "
          f"pairs matched {int(t1['pairs_matched'].sum())}")

    wall_n, tn = naive(sweep, root)
    ns = stage_seconds(tn)
    print("\n2. naive per-cell pipeline (renders, sensor model, SIFT, matching, mapping per cell)")
    print(f"   wall {wall_n:.1f} s; stages: " + ", ".join(f"{k} {v:.1f}" for k, v in ns.items()))
    print(f"   speed-up of the cached sweep: {wall_n / wall1:.2f}x  (goal >= 2.5)")
    print("   mapping / extraction per cell (naive, each cell extracts all its views): "
          + ", ".join(f"{int(r.n_views)} views {r.seconds_map / r.seconds_extract:.2f}" for r in tn.itertuples())
          + "  (goal <= 2)")
    v = tn.set_index("n_views")["seconds_cell"]
    if 40 in v.index and 120 in v.index:
        print(f"   per-cell time 120 vs 40 views (naive): {v[120]:.1f} s / {v[40]:.1f} s = {v[120] / v[40]:.2f}  "
              f"(goal <= 3.5, linear = 3)")
        c = t1.set_index("n_views")
        rec = (c["seconds_extract"] + c["seconds_match"] + c["seconds_map"])
        print(f"   reconstruction only (extract + match + map, cached run): {rec[120]:.1f} s / {rec[40]:.1f} s "
              f"= {rec[120] / rec[40]:.2f}")
    same = all(abs(a - b) < 1e-9 for a, b in zip(tn["mean_abs_pct_error"].fillna(-1), t1["mean_abs_pct_error"].fillna(-1)))
    print(f"   same numbers as the cached sweep: {same}")

    parallel = Layout(root / "jobs2", root / "jobs2-cache")
    t0 = time.perf_counter()
    run_sweep(sweep, parallel, Options(progress=False, jobs=2))
    wall2 = time.perf_counter() - t0
    print("\n3. cached, 2 jobs")
    print(f"   wall {wall2:.1f} s; throughput 2 vs 1 job: {wall1 / wall2:.2f}x  (goal >= 1.7)")

    t0 = time.perf_counter()
    again = run_sweep(sweep, serial, Options(progress=False))
    print(f"\n4. rerun of the finished sweep: {time.perf_counter() - t0:.2f} s, {again.ran} cells run")

    self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(f"\npeak memory: this process {self_kb / 1024:.0f} MiB, largest child process {child_kb / 1024:.0f} MiB")
    summary = {"wall_serial_s": wall1, "unique_work_s": unique, "wall_naive_s": wall_n, "wall_jobs2_s": wall2,
               "stages_serial": per_stage, "stages_naive": ns}
    (root / "bench.yaml").write_text(yaml.safe_dump(summary))
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
