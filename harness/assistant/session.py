"""The capture assistant (seed 001, II.B and Appendix B): keyframes from a live camera, a video
or a folder of frames, the way the paper's feature-matching app guided its acquisitions.

Each incoming frame is matched against the last kept frame (SIFT on a copy at most
:data:`LIVE_WIDTH` pixels wide, Lowe's ratio test at COLMAP's ``max_ratio`` 0.8 and a mutual
check, as COLMAP's matcher does for the sweeps' putative matches). The count for the first frame
after a keyframe is the reference; when a frame's count falls to ``threshold`` x the reference
(the paper's 30-50 % band; 0.40 by default) a photograph is taken: that frame, or the first
good one after it when it is blurred or badly exposed (:meth:`Assistant.feed`). After most of a turn the
view matches the first keyframe again (verified with a fundamental matrix): the revolution is
complete and the assistant stops.

Every frame is also checked for poor conditions, each a pure function below with its
threshold: motion blur, clipped highlights and shadows, a drop in exposure, uneven illumination
and a shallow depth of field. Once two keyframes exist the advisor (:mod:`harness.analysis.advise`) picks
the preprocessing on them.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from harness.analysis.advise import PROMPT_BAND
from harness.assistant.indicators import (
    BLUR_FRACTION,
    DARK_FRACTION,
    DOF_LIMIT,
    LIVE_WIDTH,
    OVER_FRACTION,
    UNDER_FRACTION,
    UNEVEN_LIMIT,
    Matcher,
    blur_score,
    clipped_fractions,
    geometric_inliers,
    illumination_unevenness,
    sharp_fraction,
    subject_tiles,
)
from harness.assistant.source import Frame, Source
from harness.errors import ConfigError
from harness.store.layout import atomic_write_text, json_safe, write_csv

logger = logging.getLogger(__name__)

#: Default fraction of the post-keyframe match count at which the next photograph is taken:
#: the middle of the paper's band (seed 001, Appendix B: 30-50 %).
DEFAULT_THRESHOLD = round(sum(PROMPT_BAND) / 2, 2)
THRESHOLD_SOURCE = "the middle of the paper's 30-50 % band (seed 001, Appendix B)"
HISTORY = 15
#: The revolution is complete when the first keyframe, after its matches fell under
#: AWAY_FRACTION of its reference, matches again at the threshold, with at least
#: RETURN_INLIERS fundamental-matrix inliers.
AWAY_FRACTION = 0.05
RETURN_INLIERS = 30
#: Keyframes before the revolution test starts.
MIN_KEYFRAMES = 4


# --------------------------------------------------------------------------------------------
# The assistant


@dataclass
class Seen:
    """One frame as the assistant saw it (a row of capture.csv)."""

    row: dict
    image: np.ndarray | None = None  # full resolution, until written (keyframes) or dropped
    features: tuple | None = None
    thumbnail: np.ndarray | None = None  # 120 pixels high, for the live page


@dataclass
class Assistant:
    """Keyframe selection as a state machine: :meth:`feed` one frame at a time."""

    threshold: float = DEFAULT_THRESHOLD
    matcher: Matcher = field(default_factory=Matcher)
    rows: list[dict] = field(default_factory=list)
    keyframes: list[Seen] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    done: str = ""  # why the assistant stopped, once it has

    def __post_init__(self):
        self._blur = deque(maxlen=HISTORY)
        self._lum = deque(maxlen=HISTORY)
        self._ref: int | None = None  # matches of the first frame after the last keyframe
        self._ref0: int | None = None  # ... to the first keyframe
        self._away = False
        self.last_live: np.ndarray | None = None  # the latest frame's live-size copy
        self.last_matched: np.ndarray | None = None  # its matched keypoints (pixels of last_live)

    # -- indicators --------------------------------------------------------------------------

    def _indicators(self, gray: np.ndarray) -> dict:
        blur = blur_score(gray)
        median_blur = float(np.median(self._blur)) if self._blur else blur
        over, under = clipped_fractions(gray)
        lum = float(gray.mean())
        median_lum = float(np.median(self._lum)) if self._lum else lum
        subject = subject_tiles(gray)
        uneven = illumination_unevenness(gray, subject=subject)
        sharp = sharp_fraction(gray, subject=subject)
        row = {
            "blur_score": blur, "blur_median": median_blur,
            "blurred": bool(len(self._blur) >= 3 and blur < BLUR_FRACTION * median_blur),
            "over_fraction": over, "under_fraction": under, "mean_luminance": lum,
            "over_exposed": over > OVER_FRACTION,
            "under_exposed": bool(under > UNDER_FRACTION or (len(self._lum) >= 3 and lum < DARK_FRACTION * median_lum)),
            "unevenness": uneven, "uneven_light": bool(math.isfinite(uneven) and uneven > UNEVEN_LIMIT),
            "sharp_fraction": sharp, "shallow_focus": bool(math.isfinite(sharp) and sharp < DOF_LIMIT),
        }
        # The running medians follow frames that are not themselves flagged, so a long blurred
        # or dark stretch does not become the new normal.
        if not row["blurred"]:
            self._blur.append(blur)
        if not row["under_exposed"]:
            self._lum.append(lum)
        return row

    # -- the state machine -------------------------------------------------------------------

    def feed(self, frame: Frame) -> dict:
        """Process one frame; return its row. Sets :attr:`done` when the revolution is complete.

        A blurred or badly exposed frame is never a keyframe, never the reference and never the
        trigger (its few matches are the blur's or the noise's, not the turn's): the first good
        frame at or past the threshold is kept, so a flagged frame is never kept while a good one
        follows."""
        if frame.damaged:  # a row that says so, and nothing else: never kept, never the reference
            row = {"frame": frame.index, "time_s": frame.time_s, "kept": False, "keyframe": "",
                   "matches_to_key": math.nan, "ratio": math.nan, "matches_to_first": math.nan,
                   "warnings": "damaged_frame", "damage": frame.damaged}
            self.warnings.append(f"frame {frame.index}: {frame.damaged}; skipped")
            self.rows.append(row)
            return row
        live = frame.image
        if live.shape[1] > LIVE_WIDTH:
            s = LIVE_WIDTH / live.shape[1]
            live = cv2.resize(live, (LIVE_WIDTH, round(live.shape[0] * s)), interpolation=cv2.INTER_AREA)
        gray = cv2.cvtColor(live, cv2.COLOR_BGR2GRAY)
        row = {"frame": frame.index, "time_s": frame.time_s, **self._indicators(gray)}
        feats = self.matcher.features(gray)
        row["features"] = len(feats[0])
        seen = Seen(row, frame.image, feats)
        self.last_live, self.last_matched = live, None
        row.update(matches_to_key=math.nan, ratio=math.nan, matches_to_first=math.nan, kept=False, keyframe="")
        flags = [k for k in ("blurred", "over_exposed", "under_exposed", "uneven_light", "shallow_focus") if row[k]]
        row["warnings"] = " ".join(flags)
        for k in flags:
            self.warnings.append(f"frame {frame.index}: {k.replace('_', ' ')}")
        self.rows.append(row)
        unreliable = row["blurred"] or row["over_exposed"] or row["under_exposed"]

        if not self.keyframes:
            if not unreliable:
                self._keep(seen)
            return row
        matched = self.matcher.match(self.keyframes[-1].features, feats)
        self.last_matched = feats[0][matched[:, 1]]
        m = len(matched)
        row["matches_to_key"] = m
        if self._ref is None and not unreliable:
            self._ref = max(m, 1)
            if len(self.keyframes) == 1:
                self._ref0 = self._ref  # the first keyframe's reference, for the revolution test
        if self._ref is not None:
            row["ratio"] = m / self._ref
        if unreliable:
            return row
        if len(self.keyframes) >= MIN_KEYFRAMES and self._revolution(seen):
            return row
        if row["ratio"] <= self.threshold:
            self._keep(seen)
        return row

    def _keep(self, seen: Seen) -> None:
        """Keep ``seen``, the frame just fed (``last_live`` is its live-size copy)."""
        live = self.last_live
        seen.thumbnail = cv2.resize(live, (max(1, round(live.shape[1] * 120 / live.shape[0])), 120),
                                    interpolation=cv2.INTER_AREA)
        seen.row["kept"] = True
        seen.row["keyframe"] = len(self.keyframes)
        self.keyframes.append(seen)
        self._ref = None
        if len(self.keyframes) > 2:  # only the first (for the revolution) and the last are matched
            self.keyframes[-2].features = None

    def _revolution(self, seen: Seen) -> bool:
        first = self.keyframes[0]
        matches = self.matcher.match(first.features, seen.features)
        seen.row["matches_to_first"] = len(matches)
        ratio0 = len(matches) / (self._ref0 or 1)
        if ratio0 < AWAY_FRACTION:
            self._away = True
        if self._away and ratio0 >= self.threshold:
            inliers = geometric_inliers(first.features, seen.features, matches)
            if inliers >= RETURN_INLIERS:
                self.done = (f"revolution complete at frame {seen.row['frame']}: it matches the first keyframe "
                             f"(frame {first.row['frame']}) again with {len(matches)} matches, {inliers} "
                             f"fundamental-matrix inliers")
                return True
        return False


@dataclass(frozen=True)
class AssistantOptions:
    """How `harness capture` runs (its command-line flags)."""

    threshold: float = DEFAULT_THRESHOLD
    threshold_given: bool = False  # set by --threshold (else the default and its source are printed)
    max_frames: int | None = None
    fps: float | None = None
    degrees_per_frame: float | None = None
    rpm: float | None = None  # turntable speed: with the frame rate, the degrees per frame
    candidates: Path | None = None
    apply: bool = False
    exposure: float | None = None
    gain: float | None = None
    white_balance: float | None = None
    status: bool = True
    #: Serve the live page on 127.0.0.1:PORT (0: any free port); after the capture it stays up
    #: for ``linger`` seconds (None: until Ctrl-C).
    serve: int | None = None
    linger: float | None = None


def run(source_spec: str, out: Path, opts: AssistantOptions = AssistantOptions()) -> dict:
    """Run the assistant on a source; write the keyframes, capture.csv, capture.json, capture.log
    (every keyframe and warning with its frame), the contact sheet and (after the first pair) the
    advisor's recommendation into ``out``; return the summary."""
    import sys

    import pandas as pd

    from harness.analysis.advise import default_sweep
    from harness.store.layout import claim
    from harness.sweep.parser import load_sweep

    _check_options(opts)
    # The advisor's candidates are read now, so a bad file is refused before anything is captured.
    candidate_sweep = load_sweep(opts.candidates) if opts.candidates else default_sweep()
    source = Source(source_spec, opts.fps, {"exposure": opts.exposure, "gain": opts.gain,
                                            "white_balance": opts.white_balance})
    view = None
    try:
        degrees_per_frame = _degrees_per_frame(opts, source)
        claim(Path(out), "capture", create=False)  # every check before any folder is made
        if opts.serve is not None:  # a port in use is refused before --out exists
            from harness.assistant.liveview import LiveView

            view = LiveView(opts.serve, opts.threshold)
    except BaseException:
        source.close()
        raise
    out = claim(Path(out), "capture")
    keys_dir = out / "keyframes"
    keys_dir.mkdir(exist_ok=True)
    assistant = Assistant(threshold=opts.threshold)
    if view is not None:
        view.start()
        print(f"harness capture: live page at {view.url}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    advice = _capture(source, assistant, view, keys_dir, out, candidate_sweep, opts, degrees_per_frame)
    seconds = time.perf_counter() - t0
    write_csv(out / "capture.csv", pd.DataFrame(assistant.rows))
    if opts.apply and advice and advice.get("pick_steps") is not None:
        _apply(keys_dir, out / "keyframes_preprocessed", advice["pick_steps"])
    summary = _summary(source_spec, source, assistant, advice, degrees_per_frame, seconds, opts)
    atomic_write_text(out / "capture.json", json.dumps(summary, indent=1, sort_keys=True, default=str))
    atomic_write_text(out / "capture.log", _log(source_spec, source, assistant, summary, opts))
    if assistant.keyframes:
        contact_sheet(sorted(keys_dir.glob("key_*.png")), out / "contact_sheet.png")
    if view is not None:
        view.finish(summary["stopped"])
        _linger(view, opts.linger)
    return summary


def _check_options(opts: AssistantOptions) -> None:
    if not 0 < opts.threshold < 1:
        raise ConfigError([f"--threshold {opts.threshold:g}: expected a fraction in (0, 1)"])
    for flag, value in (("--fps", opts.fps), ("--degrees-per-frame", opts.degrees_per_frame), ("--rpm", opts.rpm)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ConfigError([f"{flag} {value:g}: expected a number > 0"])
    if opts.linger is not None and not (math.isfinite(opts.linger) and opts.linger >= 0):
        raise ConfigError([f"--linger {opts.linger:g}: expected seconds >= 0"])
    if opts.rpm is not None and opts.degrees_per_frame is not None:
        raise ConfigError(["--rpm and --degrees-per-frame: give one (the degrees per frame follow from the speed)"])


def _degrees_per_frame(opts: AssistantOptions, source: Source) -> float | None:
    """The turntable's rotation between frames: given, or from --rpm and the frame rate."""
    if opts.rpm is None:
        return opts.degrees_per_frame
    if not source.fps:
        raise ConfigError([f"--rpm {opts.rpm:g}: the source has no frame rate; give --fps as well"])
    return opts.rpm * 360.0 / 60.0 / source.fps


def _capture(source: Source, assistant: Assistant, view, keys_dir: Path, out: Path, candidate_sweep,
             opts: AssistantOptions, degrees_per_frame: float | None = None) -> dict | None:
    """Feed every frame to the assistant until it is done; write each keyframe as it is kept and
    ask the advisor once the first pair exists. Returns the advice (None before a pair)."""
    import sys

    advice = None
    written = 0
    status = opts.status and sys.stderr.isatty()
    try:
        for frame in source:
            if opts.max_frames is not None and frame.index >= opts.max_frames:
                assistant.done = assistant.done or f"--max-frames {opts.max_frames} reached"
                break
            row = assistant.feed(frame)
            if view is not None:
                view.update(assistant, assistant.last_live, assistant.last_matched,
                            live_review(assistant, opts, advice, degrees_per_frame))
            while written < len(assistant.keyframes):
                k = assistant.keyframes[written]
                _write_keyframe(keys_dir, written, k)
                written += 1
                logger.info("keyframe %d: frame %d", k.row["keyframe"], k.row["frame"])
            if advice is None and len(assistant.keyframes) >= 2:
                advice = _advise(out, keys_dir, candidate_sweep)
            if status:
                print(f"\rframe {row['frame']:5d}  kept {len(assistant.keyframes):3d}  ratio "
                      f"{row['ratio']:.2f} / {opts.threshold:.2f}  {row['warnings']:40s}", end="", file=sys.stderr)
            if assistant.done:
                break
    finally:
        source.close()
        if status:
            print(file=sys.stderr)
    return advice


def live_review(assistant: Assistant, opts: AssistantOptions, advice: dict | None,
                degrees_per_frame: float | None) -> dict:
    """What the live page shows of the capture so far: the degrees per frame and implied step,
    the capture's warnings (:mod:`harness.assistant.review`) and the advisor's pick."""
    from harness.assistant.review import capture_warnings, implied_step, trigger_ratios

    kept = [k.row for k in assistant.keyframes]
    dpf = degrees_per_frame
    step = implied_step(kept, dpf)
    return {"degrees_per_frame": dpf, "implied_step_deg": step,
            "capture_warnings": capture_warnings(trigger_ratios(kept), opts.threshold, step),
            "advice_pick": (advice or {}).get("pick"), "advice_verdict": (advice or {}).get("verdict")}


def _summary(source_spec: str, source: Source, assistant: Assistant, advice: dict | None,
             degrees_per_frame: float | None, seconds: float, opts: AssistantOptions) -> dict:
    """capture.json: the source, the threshold, what was kept and why the capture stopped."""
    from harness.assistant.review import capture_warnings, implied_step, trigger_ratios

    kept = [k.row for k in assistant.keyframes]
    gaps = np.diff([r["frame"] for r in kept]) if len(kept) > 1 else np.array([])
    step = implied_step(kept, degrees_per_frame)
    ratios = trigger_ratios(kept)
    return {
        "source": {"spec": source_spec, "kind": source.kind, "fps": source.fps, "camera": source.settings},
        "threshold": opts.threshold,
        "threshold_source": "--threshold" if opts.threshold_given else THRESHOLD_SOURCE,
        "frames_seen": len(assistant.rows), "keyframes": len(kept),
        "kept": [{"keyframe": r["keyframe"], "frame": r["frame"], "time_s": r["time_s"],
                  "ratio": json_safe(r["ratio"]), "warnings": r["warnings"]} for r in kept],
        "median_gap_frames": float(np.median(gaps)) if len(gaps) else None,
        "degrees_per_frame": degrees_per_frame,
        "implied_angle_step_deg": step,
        "stopped": assistant.done or "the source ended before a full revolution was seen",
        "revolution_complete": assistant.done.startswith("revolution"),
        "warnings": assistant.warnings,
        "trigger_ratios": ratios,
        "capture_warnings": capture_warnings(ratios, opts.threshold, step),
        "advice": {k: v for k, v in (advice or {}).items() if k != "pick_steps"} or None,
        "seconds": seconds, "frames_per_second": len(assistant.rows) / seconds if seconds > 0 else None,
    }


def _log(source_spec: str, source: Source, assistant: Assistant, summary: dict, opts: AssistantOptions) -> str:
    """capture.log: every keyframe and warning with its frame, and why the capture stopped."""
    log = [f"source {source_spec} ({source.kind}), threshold {opts.threshold:g} ({summary['threshold_source']})"]
    for r in assistant.rows:
        if r["kept"]:
            log.append(f"frame {r['frame']}: keyframe {r['keyframe']} (ratio {r['ratio']:.3f})" if math.isfinite(r["ratio"])
                       else f"frame {r['frame']}: keyframe {r['keyframe']}")
        if r["warnings"]:
            log.append(f"frame {r['frame']}: warning: {r['warnings'].replace('_', ' ')}")
    log.append(f"stopped: {summary['stopped']}")
    return "\n".join(log) + "\n"


def _linger(view, seconds: float | None) -> None:
    """Keep the live page up after the capture: ``seconds``, or until Ctrl-C when None."""
    import sys

    if seconds == 0:
        view.close()
        return
    print(f"harness capture: done; the page stays at {view.url} "
          f"{'until Ctrl-C' if seconds is None else f'for {seconds:g} s'}", file=sys.stderr, flush=True)
    try:
        t_end = None if seconds is None else time.monotonic() + seconds
        while t_end is None or time.monotonic() < t_end:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        view.close()


def _write_keyframe(folder: Path, k: int, seen: Seen) -> None:
    from harness.store.integrity import write_image

    write_image(folder / f"key_{k:03d}_frame_{seen.row['frame']:06d}.png", seen.image)
    seen.image = None


def _advise(out: Path, keys_dir: Path, sweep) -> dict | None:
    """The advisor's pick on the first two keyframes (the shipped CLAHE grid unless --candidates)."""
    from harness.analysis.advise import advise, candidates, verdict_json

    images = sorted(keys_dir.glob("key_*.png"))[:2]
    try:
        a = advise(images, candidates(sweep), sweep.cells[0].config.reconstruction, out / "advice", n_first=2,
                   overlap_views=0)
    except ConfigError as exc:
        logger.warning("advisor on the first pair: %s", "; ".join(exc.problems))
        return {"error": "; ".join(exc.problems)}
    verdict = verdict_json(a)
    return {"pick": a.pick.label if a.pick else None, "highest_inliers": a.highest.label if a.highest else None,
            "verdict": (verdict or {}).get("text"),
            "same_as": f"harness advise {keys_dir} --first 2 --overlap-views 0",
            "candidates": sweep.source,
            "on_keyframes": [p.name for p in images], "pick_steps": a.pick.steps if a.pick else None}


def _apply(src: Path, dst: Path, steps) -> None:
    from harness.pipeline.preprocess import preprocess_file

    dst.mkdir(exist_ok=True)
    for p in sorted(src.glob("key_*.png")):
        preprocess_file(p, dst / p.name, steps)


def contact_sheet(files: list[Path], path: Path, width: int = 200, columns: int = 6) -> None:
    """A grid of thumbnails of ``files`` labelled with their names."""
    from harness.store.integrity import write_image

    thumbs = []
    for f in files:
        im = cv2.imread(str(f), cv2.IMREAD_COLOR)
        h = round(im.shape[0] * width / im.shape[1])
        t = cv2.resize(im, (width, h), interpolation=cv2.INTER_AREA)
        cv2.putText(t, f.stem.replace("key_", "#").replace("_frame_", " f"), (4, 14), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4, (0, 0, 255), 1, cv2.LINE_AA)
        thumbs.append(t)
    h = max(t.shape[0] for t in thumbs)
    rows = math.ceil(len(thumbs) / columns)
    sheet = np.full((rows * h, min(columns, len(thumbs)) * width, 3), 255, np.uint8)
    for i, t in enumerate(thumbs):
        r, c = divmod(i, columns)
        sheet[r * h:r * h + t.shape[0], c * width:(c + 1) * width] = t
    write_image(path, sheet)
