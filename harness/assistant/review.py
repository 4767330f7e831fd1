"""What the capture assistant says of a capture as a whole, beside each frame's warnings: when
the input is coarser than its threshold asks, and when the step between keyframes is larger
than any step that reconstructed in the shipped angle study. Pure functions of the kept frames.
"""

from __future__ import annotations

import math
import statistics

#: The largest angle step at which every view registered on every seed in the shipped angle
#: study (docs/results/angle-2048, paper rig, 2048 x 1536: 3-15 degrees all 3 seeds; 18 degrees
#: lost views on every seed and failed one; 21 and 24 degrees failed every seed). A test keeps
#: it equal to that table.
LARGEST_REGISTERED_STEP_DEG = 15.0
ANGLE_STUDY = "docs/results/angle-2048"
#: Trigger ratios whose median is under this fraction of the threshold: the frames arrive too far
#: apart for the threshold to act (each step overshoots it).
COARSE_FRACTION = 0.5


def trigger_ratios(kept: list[dict]) -> list[float]:
    """The match ratio at which each keyframe after the first was taken."""
    return [float(r["ratio"]) for r in kept[1:] if isinstance(r.get("ratio"), (int, float)) and math.isfinite(r["ratio"])]


def implied_step(kept: list[dict], degrees_per_frame: float | None) -> float | None:
    """Degrees between keyframes (the median gap in frames times the degrees per frame)."""
    gaps = [b["frame"] - a["frame"] for a, b in zip(kept, kept[1:])]
    if not degrees_per_frame or not gaps:
        return None
    return float(statistics.median(gaps)) * degrees_per_frame


def capture_warnings(ratios: list[float], threshold: float, step_deg: float | None,
                     largest: float = LARGEST_REGISTERED_STEP_DEG) -> list[str]:
    """Warnings about the capture as a whole, each naming its numbers (empty when none applies)."""
    out = []
    if len(ratios) >= 2 and statistics.median(ratios) < COARSE_FRACTION * threshold:
        out.append(f"the input is coarser than the threshold asks: keyframes were taken at match ratios "
                   f"{min(ratios):.2f}-{max(ratios):.2f} (median {statistics.median(ratios):.2f}) against a threshold "
                   f"of {threshold:.2f}, so each step overshot it and the keyframes are farther apart than the "
                   f"threshold intends; give frames closer together (a slower turn, a higher frame rate, a finer "
                   f"folder)")
    if step_deg is not None and step_deg > largest:
        out.append(f"the implied step between keyframes, {step_deg:.1f} degrees, is larger than {largest:g} degrees, "
                   f"the largest step at which every view registered in the shipped angle study ({ANGLE_STUDY}); "
                   f"expect views to fail to register")
    return out
