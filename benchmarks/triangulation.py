"""Multi-view triangulation of a target corner (harness.targets.triangulate): time per corner
and the point it finds, on a ring of N views around a corner with a few wrong detections.

    .venv/bin/python benchmarks/triangulation.py [--views 10 20 40] [--wrong 5] [--repeats 3]

Prints, per view count, the mean seconds per corner, the point and its distance from the true
corner (mm), and the views kept. Run on two commits to compare an implementation with another:
the points should agree to well below a micrometre; speed targets live here, not in tests.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pycolmap  # noqa: E402

import harness  # noqa: E402,F401  (first: it pins numpy's code paths)
from harness.geometry import look_at  # noqa: E402
from harness.targets.triangulate import View, triangulate  # noqa: E402


def ring(n: int, radius: float = 300.0, height: float = 120.0):
    cam = pycolmap.Camera(model="SIMPLE_RADIAL", width=2048, height=1536, params=[2400.0, 1024.0, 768.0, 0.01])
    views = []
    for k in range(n):
        a = 2 * math.pi * k / n
        R, t = look_at(np.array([radius * math.cos(a), radius * math.sin(a), height]), np.zeros(3))
        views.append(View(f"v{k:03d}", cam, R, t))
    return views


def observations(views, X, wrong: int, rng) -> np.ndarray:
    uv = []
    for k, v in enumerate(views):
        p = np.asarray(v.camera.img_from_cam((v.R @ X + v.t)[None]))[0]
        p = p + rng.normal(0, 0.2, 2)  # detection noise, px
        if k < wrong:
            p = p + rng.uniform(20, 60, 2)  # a wrong detection
        uv.append(p)
    return np.array(uv)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, nargs="+", default=[10, 20, 40])
    ap.add_argument("--wrong", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    X = np.array([12.0, -7.0, 25.0])
    print(f"{'views':>5} {'s/corner':>10} {'error mm':>10} {'kept':>5}  point")
    for n in args.views:
        views = ring(n)
        uv = observations(views, X, min(args.wrong, n - 2), np.random.default_rng(n))
        t0 = time.perf_counter()
        for _ in range(args.repeats):
            found = triangulate(views, uv, 2.0)
        seconds = (time.perf_counter() - t0) / args.repeats
        print(f"{n:5d} {seconds:10.4f} {np.linalg.norm(found.xyz - X):10.6f} {len(found.views):5d}  "
              f"[{found.xyz[0]:.9f}, {found.xyz[1]:.9f}, {found.xyz[2]:.9f}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
