"""What the physical rig costs and how clean its renders are (issue 13).

For each subject (default the cuboid and the dragonfly of ``scenes/``) and each rig (default
``clean`` and ``paper``), renders ``--views`` views at ``--resolution`` and prints seconds per
view, the paper rig's against the clean one's; then, on the paper rig's cuboid, each light's
radiance for each number of soft-box samples (``light_samples``), and before that the way the rig
was rendered until issue 31 (one render per light, summed), with each one's grain: the
root-mean-square difference, on the plain backdrop above the subject, from a render at
``--reference-spp``, as a percentage of full scale, beside the sensor's own noise there (read
noise 1 % of full scale and shot noise at that level). Timings
depend on the machine; run it on an idle one:

    .venv/bin/python benchmarks/rig.py [--resolution 1024 768] [--views 2] [--subjects cuboid dragonfly]
                                       [--grain-resolution 512 384] [--reference-spp 256]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

import harness  # noqa: E402,F401  (before numpy: it pins OpenBLAS, which numpy loads a copy of)
from harness.render.lights import integrator  # noqa: E402
from harness.render.rig import Renderer, intrinsics  # noqa: E402
from harness.render.sensor import sensor  # noqa: E402
from harness.subjects import subject_for  # noqa: E402
from harness.sweep.parser import parse_sweep  # noqa: E402

SCENES = {"cuboid": "scenes/cuboid-paper.yaml", "dragonfly": "scenes/dragonfly-paper.yaml"}


def config(rig: str, subject: str, resolution):
    doc = {"name": "bench", "rig": rig, "scene": SCENES[subject], "capture": {"resolution": list(resolution)}}
    return parse_sweep(doc).cells[0].config


def per_view(rig: str, subject: str, resolution, views: int) -> tuple[float, float]:
    """Seconds a view of ``views`` (9 degrees apart) spends rendering and in the sensor model,
    from a new renderer: its scene loads and kernel compilation are counted, as a capture pays
    them (once per capture where the rig's scenes are posed, once per view where not)."""
    c = config(rig, subject, resolution)
    cam = intrinsics(c.capture)
    render = sensing = 0.0
    t0 = time.perf_counter()
    renderer = Renderer(subject_for(c.scene), c.capture)
    try:
        for k in range(views):
            rgb, _, _ = renderer.render(9.0 * k)
            t1 = time.perf_counter()
            render += t1 - t0
            sensor(rgb, c.capture, np.random.default_rng([0, k]), cam, np.random.default_rng([0, k, 1]))
            t0 = time.perf_counter()
            sensing += t0 - t1
    finally:
        renderer.close()
    return render / views, sensing / views


def _render(mi, scene, spp: int, seed: int) -> np.ndarray:
    return np.array(mi.render(scene, sensor=scene.sensors()[0], spp=spp, seed=seed), dtype=np.float64)[..., :3]


def light_samples(resolution, reference_spp: int, counts=(1, 2, 3, 4, 6, 8)) -> dict:
    """On the paper rig's cuboid at 20 degrees: seconds of one radiance render with every light
    and its grain on the backdrop above the subject (rms against a render at ``reference_spp``
    with 8 samples a box) for each count of soft-box samples; and the same for the way the rig
    was rendered before (issue 31): one render per light with Mitsuba's ``direct``, summed."""
    c = config("paper", "cuboid", resolution)
    renderer = Renderer(subject_for(c.scene), c.capture)
    mi, spp = renderer.mi, c.capture.spp
    out: dict = {"spp": spp, "rows": []}
    try:
        def scene(k: int):
            return mi.load_dict(renderer.scene_dict(20.0) | {"integrator": integrator(k)})

        ref = _render(mi, scene(8), reference_spp, 99)
        band = slice(0, ref.shape[0] // 6)  # the backdrop above the subject
        level = float(ref[band].mean())
        sensor = float(np.sqrt(c.capture.noise ** 2 + level / c.capture.full_well))  # read and shot
        out.update(level_pct=100 * level, sensor_pct=100 * sensor, noise_pct=100 * c.capture.noise)

        def row(name, render):
            render()  # compiles the kernels
            t0 = time.perf_counter()
            img = render()
            seconds = time.perf_counter() - t0
            grain = float(np.sqrt(np.mean((img[band] - ref[band]) ** 2)))
            out["rows"].append((name, seconds, 100 * grain, 100 * float(np.hypot(sensor, grain) / sensor - 1)))

        def per_light():  # before: each light apart (Mitsuba's direct), the renders summed
            total = 0.0
            for name in renderer.lights():
                d = renderer.scene_dict(20.0, (), (name,))
                if name == "lamp":
                    d["integrator"] = {"type": "direct"}
                    d["sensor"]["sampler"] = dict(d["sensor"]["sampler"], type="independent")
                else:
                    d["integrator"] = {"type": "direct", "emitter_samples": 4, "bsdf_samples": 0}
                total = total + _render(mi, mi.load_dict(d), spp, 1)
            return total

        row("before: a render per light (4 samples a box)", per_light)
        for k in counts:
            row(f"one render, {k} sample{'s' if k > 1 else ''} a box", lambda k=k: _render(mi, scene(k), spp, 1))
    finally:
        renderer.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, nargs=2, default=(1024, 768))
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--subjects", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--reference-spp", type=int, default=256)
    ap.add_argument("--grain-resolution", type=int, nargs=2, default=(512, 384),
                    help="the size at which each light-sample count is timed and its grain measured")
    args = ap.parse_args(argv)
    w, h = args.resolution
    print(f"rig benchmark at {w}x{h}: seconds a view, render + sensor model, over {args.views} views from a new "
          "renderer (scene loads and kernel compilation included); goal (issue 31): paper at most 3x clean")
    print("| subject | clean render | clean sensor | clean s/view | paper render | paper sensor | paper s/view | paper / clean |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for subject in args.subjects:
        cr, cs = per_view("clean", subject, args.resolution, args.views)
        pr, ps = per_view("paper", subject, args.resolution, args.views)
        print(f"| {subject} | {cr:.2f} | {cs:.2f} | {cr + cs:.2f} | {pr:.2f} | {ps:.2f} | {pr + ps:.2f} | "
              f"{(pr + ps) / (cr + cs):.1f}x |", flush=True)
    p = light_samples(args.grain_resolution, args.reference_spp)
    print(f"\npaper rig, cuboid at 20 degrees, {p['spp']} spp: the radiance of every light, and its grain on the "
          f"backdrop (level {p['level_pct']:.1f} % of full scale; rms against {args.reference_spp} spp), beside the "
          f"sensor's noise there ({p['sensor_pct']:.2f} %: read {p['noise_pct']:.1f} % and shot)")
    print("| render | seconds | grain, % of full scale | sensor noise + grain, over the sensor's alone |")
    print("| --- | --- | --- | --- |")
    for name, seconds, grain, extra in p["rows"]:
        print(f"| {name} | {seconds:.2f} | {grain:.2f} | +{extra:.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
