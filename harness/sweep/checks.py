"""Checks across a sweep's sections that no single option can make: lens pairs, photographed
scenes, targets, references and the pycolmap options' bounds.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from harness.options import CaptureOptions, Spec
from harness.subjects import get_subject
from harness.sweep.grid import MAX_PIXELS, Limits, axis_values
from harness.userfiles import show_value

if TYPE_CHECKING:
    from harness.sweep.parser import _Parser

logger = logging.getLogger(__name__)


#: Pairs of capture options of which a sweep sets one: the second replaces the first.
_LENS_PAIRS = (("fov_deg", "focal_length_mm"), ("aperture_mm", "f_number"))


#: Ranges for pycolmap options that have no ``check()`` of their own (TwoViewGeometryOptions).
PYCOLMAP_BOUNDS = {
    ("TwoViewGeometryOptions", "min_num_inliers"): Spec(int, lo=0, hi=1_000_000),
    ("TwoViewGeometryOptions", "min_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "min_E_F_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "max_H_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "watermark_min_inlier_ratio"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "watermark_border_size"): Spec(float, lo=0.0, hi=1.0),
    ("TwoViewGeometryOptions", "watermark_detection_max_error"): Spec(float, lo=0.0, lo_open=True, hi=1e4),
    ("TwoViewGeometryOptions", "stationary_matches_max_error"): Spec(float, lo=0.0, lo_open=True, hi=1e4),
}


def pycolmap_rejects(class_name: str, key: str, value: Any) -> str | None:
    """Why pycolmap refuses ``key = value`` on a fresh ``class_name`` (None when it accepts).

    Setting the attribute checks its type; the object's own ``check()`` (COLMAP's option
    validation, where it exists) checks its range, and its log line says what failed.
    """
    import pycolmap

    probe = getattr(pycolmap, class_name)()
    try:
        setattr(probe, key, value)
    except (TypeError, ValueError, OverflowError) as exc:
        return str(exc).splitlines()[0][:200]
    if not hasattr(probe, "check"):
        return None
    import tempfile

    from harness.machine import redirect_native_stderr

    with tempfile.TemporaryDirectory(prefix="harness-check-") as tmp:
        log = Path(tmp) / "check.log"
        with redirect_native_stderr(log):
            ok = probe.check()
        text = log.read_text(errors="replace")
    if ok:
        return None
    failed = re.findall(r"Check failed: (.*)", text)
    return failed[0].strip() if failed else f"{class_name}.check() failed"


def check_lens(p: _Parser, capture: Any, origin: dict[str, str]) -> None:
    """The lens is given one way: a field of view or a focal length, an aperture or an f-number
    (which needs the focal length)."""
    if not isinstance(capture, dict):
        return
    where = lambda key: f" (set in {origin[key]})" if key in origin else ""  # noqa: E731
    for old, new in _LENS_PAIRS:
        if old in capture and new in capture and capture[new] is not None:
            p.problem(f"capture.{old}", f"{show_value(capture[old])}{where(old)} conflicts with {new} "
                                        f"{show_value(capture[new])}{where(new)}, which sets it; give one of the two "
                                        f"({new}: null gives {old} back)")
    if capture.get("f_number") is not None and capture.get("focal_length_mm") is None:
        p.problem("capture.f_number", f"{show_value(capture['f_number'])}{where('f_number')} needs the lens's "
                                      f"focal_length_mm (the aperture is focal length / f-number)")


def check_photographed(p: _Parser, tree: dict, capture: Any, reconstruction: Any = None) -> None:
    """A subject that is photographed, not rendered: only ``capture.angle_step`` applies. For one
    revolution (the folder's ``angle_step``) it is a multiple of the folder's step and defaults
    to it; with ``angles`` it subsamples the ring when given; for a set as it comes it is refused
    and stands for the ring's mean step (360 / photographs). Without an order to rely on,
    matching is exhaustive unless the sweep names a matcher."""
    if "type" not in tree["scene"] or get_subject(tree["scene"]["type"]).rendered:
        return
    from harness.subjects.photos import CAPTURE_KEYS, step_problems

    for key in capture if isinstance(capture, dict) else ():
        if key not in CAPTURE_KEYS:
            p.problem(f"capture.{key}", f"photographs are not rendered; only {', '.join(CAPTURE_KEYS)} applies "
                                        f"to a {tree['scene']['type']} scene (remove {key})")
    folder_step = tree["scene"].get("angle_step")
    given = isinstance(capture, dict) and "angle_step" in capture
    if folder_step is None:
        from harness.subjects.photos import photo_files

        reconstruction = reconstruction if isinstance(reconstruction, dict) else {}
        if "matcher" not in reconstruction:  # no order to rely on: every pair
            tree["reconstruction"]["matcher"] = "exhaustive"
        if tree["scene"].get("angles"):
            tree["scene"]["subsample"] = given
        elif given:
            p.problem("capture.angle_step", "a folder without angle_step or angles is a set as it comes: every "
                                            "photograph is used; give scene.angles (a CSV of name,angle_deg) to "
                                            "take photographs at a step")
        images = tree["scene"].get("images")
        if not given and isinstance(images, str) and Path(images).is_dir():
            n = len(photo_files(Path(images)))
            if n:  # the row's angle_step: the ring's mean step (its n_views is then n)
                tree["capture"]["angle_step"] = 360.0 / n
            if n > 300 and tree["reconstruction"].get("matcher") == "exhaustive":
                logger.warning("%s: %d photographs matched exhaustively: %d pairs; a few hundred images take hours on "
                               "2 cores (matcher: sequential with angles is cheaper)", images, n, n * (n - 1) // 2)
        return
    if not isinstance(folder_step, float):
        return
    if "angle_step" not in tree["capture"]:
        tree["capture"]["angle_step"] = folder_step
    for message in step_problems(folder_step, axis_values(p, tree, "capture.angle_step", folder_step)):
        p.problem("capture.angle_step", message)


def target_problems(cls, scene) -> list[tuple[str, str]]:
    """A scene's targets against its subject: where they are printed, and what a subject with
    no lengths of its own (or no ground truth) needs of them."""
    from harness.targets.markers import check_for_rendering

    targets = scene.targets
    if targets is None and getattr(scene, "truth", None) is not None:
        return []  # measured against the calibrated cameras
    if targets is None:
        what = (f"a {cls.name} has no lengths of its own and is" if cls.rendered
                else "photographs have no lengths of their own and are (or against a truth: model)")
        return [] if cls.references else [("scene.targets", f"missing; {what} measured by the scale bars of "
                                                            f"targets (a targets file)")]
    if not cls.rendered:
        return [("scene.targets", f"bar {b.name}: no length_mm; on photographs every bar needs the calipers' "
                                  f"number") for b in targets.bars if b.length_mm is None]
    subject = cls(scene)
    return [("scene.targets", m) for m in check_for_rendering(targets, subject.flat_faces(),
                                                              subject.footprint_radius_mm(), "targets")]


def check_reference(p: _Parser, tree: dict) -> None:
    """``measurement.reference`` must be one of the subject's reference lengths (of every
    subject, in a list of scenes)."""
    for scene in (p.scenes.values() if p.scenes else [tree["scene"]]):
        if "type" in scene:
            check_reference_of(p, tree, get_subject(scene["type"]))


def check_reference_of(p: _Parser, tree: dict, cls) -> None:
    for value in axis_values(p, tree, "measurement.reference", None):
        if value is not None and not cls.references:
            p.problem("measurement.reference", f"{show_value(value)}: a {cls.name} has no lengths of its own; the "
                                               f"reference of its scale bars is the targets file's reference")
            continue
        if value is not None and value not in cls.references:
            p.problem("measurement.reference", f"{show_value(value)} is not a reference length of the {cls.name}; "
                                               f"accepted: {', '.join(repr(r) for r in cls.references)}, or null "
                                               f"(the {cls.name}'s own: {cls.references[0]!r})")


def check_work(p: _Parser, tree: dict, limits: Limits) -> None:
    """Options that are each in range but together imply work no machine should start."""
    defaults = CaptureOptions()
    for step in axis_values(p, tree, "capture.angle_step", defaults.angle_step):
        if isinstance(step, (int, float)) and step > 0:
            views = CaptureOptions(angle_step=float(step)).n_views
            if views > limits.max_views:
                p.problem("capture.angle_step", f"{step:g} degrees gives {views} views per revolution, over the "
                                                f"limit of {limits.max_views} (a {360 / limits.max_views:g}-degree "
                                                f"step); raise it with --max-views {views}")
    resolutions = [r for r in axis_values(p, tree, "capture.resolution", defaults.resolution)
                   if isinstance(r, tuple) and len(r) == 2 and all(isinstance(v, int) for v in r)]
    shrink = 1.0  # the smallest size the chain's resize steps can give
    for i, step in enumerate(tree.get("preprocess", [])):
        if step.get("op") == "resize":
            path = f"preprocess[{i}].factor"
            factors = next((list(a.values) for a in p.axes if a.path == path), [step.get("factor")])
            factors = [f for f in factors if isinstance(f, (int, float))]
            if factors:
                shrink *= min(factors)
                if resolutions and min(min(r) for r in resolutions) * shrink < 16:
                    p.problem(path, f"{min(factors):g} shrinks a {min(min(r) for r in resolutions)}-pixel side below "
                                    f"16 pixels (where no feature can be found); raise the factor or the resolution")
                    break
    for res in resolutions:
        if res[0] * res[1] > MAX_PIXELS:
            p.problem("capture.resolution", f"{list(res)} is {res[0] * res[1] / 1e6:.0f} Mpx per view, over the "
                                            f"limit of {MAX_PIXELS / 1e6:.0f} Mpx")
