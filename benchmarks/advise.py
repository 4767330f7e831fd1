"""Benchmark of `harness advise`: 10 candidate settings on 3 images at 1024 x 768.

Target (issue 4): under a minute on this 2-core machine. The three views (9 degrees apart) of the
cuboid are rendered once into a temporary folder (not timed); the advisor is then timed with
pycolmap on every core and on one thread. Prints seconds in total and per setting.

    .venv/bin/python benchmarks/advise.py [--resolution 1024 768] [--settings 10]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import cv2  # noqa: E402
import numpy as np  # noqa: E402

import harness  # noqa: E402,F401  (before numpy: it pins OpenBLAS, which numpy loads a copy of)
from harness.analysis.advise import Candidate, advise  # noqa: E402
from harness.options import CaptureOptions, PreprocessStep, ReconstructionOptions  # noqa: E402
from harness.render.rig import Renderer  # noqa: E402
from harness.render.sensor import sensor  # noqa: E402
from harness.subjects.cuboid import Cuboid, CuboidOptions  # noqa: E402

CLIPS = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0)


def render(folder: Path, capture: CaptureOptions) -> list[Path]:
    scene = CuboidOptions(size_mm=(60.0, 40.0, 30.0), texture="noise", texture_contrast=0.3)
    renderer = Renderer(Cuboid(scene), capture)
    paths = []
    try:
        for i in range(3):
            rgb, _, _ = renderer.render(i * capture.angle_step)  # radiance, positions, labels
            img = sensor(rgb, capture, np.random.default_rng(i))
            p = folder / f"view_{i:03d}.png"
            cv2.imwrite(str(p), img[..., ::-1])
            paths.append(p)
    finally:
        renderer.close()
    return paths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, nargs=2, default=(1024, 768))
    ap.add_argument("--settings", type=int, default=len(CLIPS), help=f"how many of the {len(CLIPS)} clip limits")
    args = ap.parse_args()
    w, h = args.resolution
    capture = CaptureOptions(angle_step=9.0, resolution=(w, h), spp=16, noise=0.01)
    cands = [Candidate(f"clahe {c}", c, (PreprocessStep("clahe", (("clip_limit", c), ("tile_grid", 8))),))
             for c in CLIPS[: args.settings]]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        images = render(tmp, capture)
        print(f"rendered 3 views at {w}x{h} in {time.perf_counter() - t0:.1f} s (not part of the target)")
        for threads in (os.cpu_count() or 1, 1):
            t0 = time.perf_counter()
            a = advise(images, cands, ReconstructionOptions(), tmp / f"out{threads}", overlap_views=0,
                       angle_step=9.0, threads=threads)
            wall = time.perf_counter() - t0
            print(f"advise, {len(cands)} settings x 3 images, {threads} thread(s): {wall:.1f} s wall "
                  f"({wall / len(cands):.2f} s per setting; target < 60 s), pick: {a.pick.label}")


if __name__ == "__main__":
    main()
