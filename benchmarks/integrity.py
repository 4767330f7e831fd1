"""What the integrity checks cost a cell at the paper's size (2048 x 1536, 9-degree set).

Every cell verifies its capture and its preprocessed image set against their manifests twice
(before it uses them and after it ran), and every feature and match entry is checked as it is
read. Hashing cost depends only on bytes, so this writes a capture-sized folder of random files
(per view: a 5.6 MB image, a 0.1 MB label map, 25 MB of ground-truth positions, the sizes of
a 2048 x 1536 view) and times the manifest and the checks. Run:
``.venv/bin/python benchmarks/integrity.py [--views 40] [--scale 1.0]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

import harness  # noqa: E402,F401  (before numpy: it pins OpenBLAS, which numpy loads a copy of)
from harness.store.integrity import load_npz, save_npz, verify_manifest, write_manifest  # noqa: E402

VIEW_FILES = {"images/view_{:03d}.png": 5.6e6, "labels/view_{:03d}.png": 0.1e6,
              "positions/view_{:03d}.npz": 25e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, default=40)
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the paper-size bytes (tests use 0.01)")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="harness-integrity-"))
    try:
        capture = root / "capture"
        total = 0
        for i in range(args.views):
            for pattern, size in VIEW_FILES.items():
                p = capture / pattern.format(i)
                p.parent.mkdir(parents=True, exist_ok=True)
                n = int(size * args.scale)
                p.write_bytes(os.urandom(n))
                total += n
        t0 = time.perf_counter()
        write_manifest(capture)
        t_write = time.perf_counter() - t0
        t0 = time.perf_counter()
        assert verify_manifest(capture) == []
        t_verify = time.perf_counter() - t0
        # One feature entry of a 2048 x 1536 image: 8192 keypoints x 6 floats, 8192 x 128 bytes.
        kp = np.random.default_rng(0).random((8192, 6), dtype=np.float32)
        desc = np.random.default_rng(1).integers(0, 255, (8192, 128), dtype=np.uint8)
        t0 = time.perf_counter()
        for k in range(args.views):
            save_npz(root / "features" / f"{k}.npz", keypoints=kp, descriptors=desc, type=np.array("SIFT"))
        t_fwrite = (time.perf_counter() - t0) / args.views
        t0 = time.perf_counter()
        for k in range(args.views):
            load_npz(root / "features" / f"{k}.npz")
        t_fread = (time.perf_counter() - t0) / args.views
        mib = total / 2**20
        print(f"capture of {args.views} views, {mib:.0f} MiB")
        print("| figure | measured |\n| --- | --- |")
        print(f"| manifest written once per capture | {t_write:.2f} s ({mib / t_write:.0f} MiB/s) |")
        print(f"| one verification | {t_verify:.2f} s ({mib / t_verify:.0f} MiB/s) |")
        print(f"| per cell (capture checked twice; preprocessed set, about a fifth of it, twice) | "
              f"{2 * t_verify * 1.2:.2f} s |")
        print(f"| one feature entry written / read with its checksum | {t_fwrite * 1000:.1f} ms / "
              f"{t_fread * 1000:.1f} ms |")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
