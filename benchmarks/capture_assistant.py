"""Benchmark of `harness capture` on a rendered video: frames per second against the goal.

A continuous revolution of the cuboid is rendered at ``--step`` degrees per frame (with the
sensor model, through the stage cache), written as an MJPG video with a few frames motion-blurred
and a stretch under-exposed, and run through the capture assistant. Prints frames per second
(goal: at least 5 at 640 x 480 on the project's 2-core machine), the keyframes, where it
stopped and what it flagged.

    python benchmarks/capture_assistant.py                       # 640 x 480, 1-degree steps
    python benchmarks/capture_assistant.py --resolution 320 240 --step 2   # quicker
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import cv2  # noqa: E402
import numpy as np  # noqa: E402

import harness  # noqa: E402,F401  (before numpy: it pins OpenBLAS, which numpy loads a copy of)
from harness.options import CaptureOptions  # noqa: E402
from harness.render.capture import make_capture  # noqa: E402
from harness.store.layout import Layout  # noqa: E402
from harness.subjects.cuboid import CuboidOptions  # noqa: E402

GOAL_FPS = 5.0


def motion_blur(image: np.ndarray, length: int) -> np.ndarray:
    """Horizontal motion blur over ``length`` pixels (the table turning during the exposure)."""
    kernel = np.zeros((length, length), np.float32)
    kernel[length // 2, :] = 1.0 / length
    return cv2.filter2D(image, -1, kernel)


def make_video(path: Path, cache: Path, resolution=(320, 240), step: float = 2.0, extra_deg: float = 40.0,
               blurred=(), dark=(), dark_gain: float = 0.35, fps: float = 10.0, spp: int = 1) -> dict:
    """Render one revolution (and ``extra_deg`` more, repeating the first views) of the cuboid as
    an MJPG video; frames in ``blurred`` get motion blur, frames in ``dark`` are under-exposed.
    Returns what was made, frame by frame."""
    capture = CaptureOptions(angle_step=step, resolution=tuple(resolution), spp=spp, noise=0.005)
    folder = make_capture(Layout(cache / "results", cache), CuboidOptions(), capture, seed=0).path
    views = sorted((folder / "images").glob("view_*.png"))
    n = len(views) + int(round(extra_deg / step))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, tuple(resolution))
    if not writer.isOpened():
        raise RuntimeError("OpenCV cannot write an MJPG video here")
    blur_px = max(5, resolution[0] // 30)
    for i in range(n):
        image = cv2.imread(str(views[i % len(views)]))
        if i in blurred:
            image = motion_blur(image, blur_px)
        if i in dark:
            image = np.clip(image.astype(np.float32) * dark_gain, 0, 255).astype(np.uint8)
        writer.write(image)
    writer.release()
    return {"frames": n, "views_per_revolution": len(views), "step_deg": step, "fps": fps,
            "blurred": sorted(blurred), "dark": sorted(dark), "render_folder": str(folder)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", type=int, nargs=2, default=(640, 480))
    ap.add_argument("--step", type=float, default=1.0, help="degrees per frame (default 1)")
    ap.add_argument("--keep", type=Path, help="work here and keep the folders (default: a temp dir)")
    args = ap.parse_args()
    from harness.assistant.session import AssistantOptions, run

    with tempfile.TemporaryDirectory(prefix="harness-bench-capture-") as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        per_rev = int(360 / args.step)
        blurred = {per_rev // 5, per_rev // 5 + 1}
        dark = set(range(per_rev // 2, per_rev // 2 + max(3, per_rev // 20)))
        t0 = time.perf_counter()
        made = make_video(root / "turn.avi", root / "cache", args.resolution, args.step, blurred=blurred, dark=dark)
        print(f"rendered {made['frames']} frames at {args.resolution[0]} x {args.resolution[1]}, "
              f"{args.step:g} degrees per frame, in {time.perf_counter() - t0:.1f} s")
        s = run(str(root / "turn.avi"), root / "out", AssistantOptions(degrees_per_frame=args.step, status=False))
        fps = s["frames_per_second"]
        goal = f"goal >= {GOAL_FPS:g}: {'met' if fps >= GOAL_FPS else 'NOT met'}" if tuple(args.resolution) == (640, 480) \
            else f"the goal of {GOAL_FPS:g} is for 640 x 480"
        print(f"frames per second: {fps:.1f} ({goal}); includes the advisor on the first pair")
        print(f"keyframes: {s['keyframes']} of {s['frames_seen']} frames, at frames "
              f"{[k['frame'] for k in s['kept']]}; implied step {s['implied_angle_step_deg']} degrees")
        print(f"stopped: {s['stopped']}")
        flagged = sorted({int(w.split()[1].rstrip(':')) for w in s["warnings"]})
        print(f"flagged frames: {flagged}; made blurred {sorted(blurred)}, dark {sorted(dark)}")
        print(json.dumps({"fps": fps, "keyframes": s["keyframes"], "frames_seen": s["frames_seen"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
