"""Where a cuboid's dense surface sits against the truth, face by face: a diagnostic.

For each cell folder given (a cell of a sweep with the dense stage on, whose render folder is
still in the cache), the dense cloud is labelled by the render's ground truth and aligned to it
by the robust similarity the measurement uses (``harness.pipeline.measure.point_errors``). For every face
(and the turntable) it prints the median and interquartile range of the signed offset of its
points from their true positions along the face's outward normal, in mm: positive is outside
the true surface. Opposite faces both outside make that length read long.

    .venv/bin/python scripts/face_offsets.py results/convolution/cells/0012-*  [--out table.md]

Not part of the measurement (no column of the results table comes from it); its known answer
is tested (tests/test_dense.py: a face pushed 0.5 mm out reads +0.5). It reads only the cell's
record (JSON), its model, its PLY cloud and the render's sealed ground truth; a folder that is
not such a cell is refused (exit 2), and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

import harness  # noqa: E402,F401  (before numpy: it pins OpenBLAS, which numpy loads a copy of)
from harness.errors import ConfigError  # noqa: E402
from harness.pipeline.measure import Truth, label_dense, load_cloud, load_model, point_errors  # noqa: E402

SKIP = ("none", "backdrop")


def face_offsets(points, truth) -> list[tuple[str, int, float, float, float]]:
    """``(part, points, median, first quartile, third quartile)`` of the signed offset (mm) of
    each part's points from their true positions along its outward normal, after the robust
    similarity fit; ``points`` as :func:`harness.pipeline.measure.label_dense` labels them."""
    sim = point_errors(points, truth, 20000)["_similarity"]
    names = {v: k for k, v in points.part_ids.items()}
    ok = np.all(np.isfinite(points.gt_xyz), axis=1)
    subject = ok & ~np.isin(points.part, [i for i, n in names.items() if n in SKIP + ("turntable",)])
    lo, hi = points.gt_xyz[subject].min(axis=0), points.gt_xyz[subject].max(axis=0)
    centre = (lo + hi) / 2  # of the subject's true bounding box
    rows = []
    for pid, name in sorted(names.items()):
        sel = (points.part == pid) & ok
        if name in SKIP or sel.sum() < 50:
            continue
        gt = points.gt_xyz[sel]
        mean = gt.mean(axis=0)
        normal = np.linalg.svd(gt - mean, full_matrices=False)[2][2]
        if name != "turntable" and np.dot(mean - centre, normal) < 0:
            normal = -normal
        if name == "turntable" and normal[2] > 0:  # the disc's outside is below it
            normal = -normal
        d = (sim.apply(points.xyz[sel]) - gt) @ normal
        rows.append((name, int(sel.sum()), float(np.median(d)), *map(float, np.percentile(d, [25, 75]))))
    return rows


def offsets(cell: Path) -> list[tuple[str, int, float, float, float]]:
    """:func:`face_offsets` of a sweep's cell folder (its record, model, cloud and render)."""
    record = json.loads((cell / "record.json").read_text())
    truth = Truth(Path(record["render_dir"]))
    rec = load_model(Path(record["model_dir"]) if record.get("model_dir") else cell / "sparse" / "0")
    return face_offsets(label_dense(load_cloud(cell / "dense.ply", rec), truth), truth)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cells", nargs="+", type=Path, help="cell folders (results/<sweep>/cells/<cell>)")
    ap.add_argument("--out", type=Path, help="also write the table here")
    args = ap.parse_args(argv)
    lines = ["| cell | part | points | median offset (mm) | interquartile range (mm) |", "|---|---|---|---|---|"]
    for cell in args.cells:
        try:
            rows = offsets(cell)
        except (ConfigError, OSError, ValueError, KeyError) as exc:
            print(f"{cell}: not a cell with a dense cloud and its ground truth: {exc}", file=sys.stderr)
            return 2
        for name, n, med, q1, q3 in rows:
            lines.append(f"| {cell.name} | {name} | {n} | {med:+.3f} | {q1:+.3f} to {q3:+.3f} |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
