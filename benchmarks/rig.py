"""What the physical rig costs and how clean its renders are (issue 13).

For each subject (default the cuboid and the dragonfly of ``scenes/``) and each rig (default
``clean`` and ``paper``), renders ``--views`` views at ``--resolution`` and prints seconds per
view, the paper rig's against the clean one's; then, on the paper rig's cuboid, each light's
render alone (the lamp, one soft box) and the soft box's grain: the root-mean-square difference,
on the plain backdrop above the subject, between its render at the rig's samples and one at
``--reference-spp``, as a percentage of full scale (the sensor's read noise is 1 %). Timings
depend on the machine; run it on an idle one:

    .venv/bin/python benchmarks/rig.py [--resolution 1024 768] [--views 2] [--subjects cuboid dragonfly]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

import harness  # noqa: E402,F401  (before numpy: it pins OpenBLAS, which numpy loads a copy of)
from harness.render.rig import Renderer  # noqa: E402
from harness.subjects import subject_for  # noqa: E402
from harness.sweep.parser import parse_sweep  # noqa: E402

SCENES = {"cuboid": "scenes/cuboid-paper.yaml", "dragonfly": "scenes/dragonfly-paper.yaml"}


def config(rig: str, subject: str, resolution):
    doc = {"name": "bench", "rig": rig, "scene": SCENES[subject], "capture": {"resolution": list(resolution)}}
    return parse_sweep(doc).cells[0].config


def per_view(rig: str, subject: str, resolution, views: int) -> float:
    c = config(rig, subject, resolution)
    renderer = Renderer(subject_for(c.scene), c.capture)
    try:
        renderer.render(0.0)  # compiles the kernels, which the sweep's later views reuse
        t0 = time.perf_counter()
        for k in range(views):
            renderer.render(9.0 * (k + 1))
        return (time.perf_counter() - t0) / views
    finally:
        renderer.close()


def light_passes(resolution, reference_spp: int) -> dict:
    c = config("paper", "cuboid", resolution)
    renderer = Renderer(subject_for(c.scene), c.capture)
    mi, out = renderer.mi, {}
    try:
        for name in ("lamp", "softbox_left"):
            scene = mi.load_dict(renderer.scene_dict(20.0, (), (name,)))
            np.array(mi.render(scene, spp=c.capture.spp, seed=0))
            t0 = time.perf_counter()
            img = np.array(mi.render(scene, spp=c.capture.spp, seed=1))[..., :3]
            out[name] = time.perf_counter() - t0
            if name == "softbox_left":
                ref = np.array(mi.render(scene, spp=reference_spp, seed=2))[..., :3]
                band = slice(0, img.shape[0] // 6)  # the backdrop above the subject
                out["grain_pct"] = 100 * float(np.sqrt(np.mean((img[band] - ref[band]) ** 2)))
                out["level_pct"] = 100 * float(ref[band].mean())
        out["spp"], out["light_samples"] = c.capture.spp, c.capture.light_samples
    finally:
        renderer.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, nargs=2, default=(1024, 768))
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--subjects", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--reference-spp", type=int, default=256)
    args = ap.parse_args(argv)
    w, h = args.resolution
    print(f"rig benchmark at {w}x{h}, {args.views} views per subject and rig")
    print("| subject | clean s/view | paper s/view | paper / clean |")
    print("| --- | --- | --- | --- |")
    for subject in args.subjects:
        clean = per_view("clean", subject, args.resolution, args.views)
        paper = per_view("paper", subject, args.resolution, args.views)
        print(f"| {subject} | {clean:.2f} | {paper:.2f} | {paper / clean:.1f}x |")
    p = light_passes(args.resolution, args.reference_spp)
    print(f"paper rig, cuboid, one render of each light at {p['spp']} spp: lamp {p['lamp']:.2f} s, "
          f"one soft box {p['softbox_left']:.2f} s ({p['softbox_left'] / p['lamp']:.1f}x, "
          f"{p['light_samples']} light samples a sample)")
    print(f"soft-box grain on the backdrop: {p['grain_pct']:.2f} % of full scale rms at a level of "
          f"{p['level_pct']:.1f} % (against {args.reference_spp} spp; the sensor's read noise is 1 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
