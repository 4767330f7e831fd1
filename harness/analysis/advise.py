"""The early-inlier advisor (paper Sec. IV.B and V): choose a preprocessing from the first few
images alone, with no reconstruction, and check that consecutive views overlap enough.

For each candidate setting, the first ``n_first`` images (default 3) in turntable order are
preprocessed, SIFT features are extracted and consecutive pairs matched and geometrically
verified with the same pycolmap options a sweep uses, so the figures equal a sweep cell's
``first3_*`` columns for the same images. The recommendation is
:func:`harness.analysis.rules.compromise` over the candidates in sweep order.

The overlap check follows the paper's capture app (Appendix B), which counted ratio-test
matches between the last photo taken and the live view, and prompted for the next photo when
they fell to 30-50 % of the count just after the last photo. Here view 0 is matched with views
1..K; the putative matches of pair (0, k) relative to pair (0, 1), the closest available
stand-in for the app's reference, tell at which multiple of the input step the app would have
prompted (ratio <= 50 %) and beyond which it would have been too late (< 30 %).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from harness.analysis.figstyle import COLUMN_WIDTH_IN, new_figure, save_figure, styled
from harness.analysis.load import value_label
from harness.analysis.rules import compromise, highest_inliers
from harness.errors import ConfigError
from harness.machine import redirect_native_stderr
from harness.options import PreprocessStep, ReconstructionOptions
from harness.pipeline.preprocess import describe_steps
from harness.pipeline.reconstruct import extract, match_pairs
from harness.pipeline.sfm_stats import database_counts, summarise_pairs
from harness.store.layout import atomic_write_text, view_name, write_csv
from harness.subjects.photos import IMAGE_SUFFIXES  # noqa: E402 - one list of photograph suffixes
from harness.sweep.grid import Sweep

logger = logging.getLogger(__name__)
#: The app prompted for a new photo when matches fell between these fractions of its reference.
PROMPT_BAND = (0.30, 0.50)


@dataclass(frozen=True)
class Candidate:
    """One preprocessing setting to try, in the order the sweep lists it."""

    label: str
    value: object  # the swept value (for ordering and plots); the label when several vary
    steps: tuple[PreprocessStep, ...]


def candidates(sweep: Sweep) -> list[Candidate]:
    """The distinct preprocessing chains of a sweep, in cell order."""
    pre_axes = [a.path for a in sweep.axes if a.path.startswith("preprocess")]
    out, seen = [], set()
    for cell in sweep.cells:
        steps = cell.config.preprocess
        if steps in seen:
            continue
        seen.add(steps)
        values = dict(cell.axis_values)
        value = values[pre_axes[0]] if len(pre_axes) == 1 else describe_steps(steps)
        out.append(Candidate(describe_steps(steps), value, steps))
    return out


#: The candidates when `harness advise` is given only a folder of photographs: the shipped
#: CLAHE sweep's grid (sweeps/clahe.yaml; a test keeps the two equal).
DEFAULT_SETTINGS = {"name": "clahe", "scene": {"type": "cuboid"},
                    "preprocess": [{"op": "clahe", "clip_limit": [0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0],
                                    "tile_grid": 8}]}


def default_sweep() -> Sweep:
    """The shipped CLAHE grid as a sweep, for candidates when no sweep file is given."""
    from harness.sweep.parser import parse_sweep

    return parse_sweep(DEFAULT_SETTINGS, source="the shipped CLAHE grid")


def list_images(folder: Path) -> list[Path]:
    """Image files of a folder in name order (taken as turntable order); ConfigError when the
    path is not a folder or holds no images."""
    folder = Path(folder)
    if not folder.exists():
        raise ConfigError([f"{folder}: no such folder"])
    if not folder.is_dir():
        raise ConfigError([f"{folder}: is a file; expected a folder of photographs in turntable order"])
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not files:
        raise ConfigError([f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)})"])
    return files


def check_images(files: list[Path], at_least: int = 2) -> None:
    """Refuse (ConfigError, every bad file listed) photographs that do not decode completely
    (a non-image, a truncated JPEG or PNG) or that differ in size, and fewer than ``at_least``."""
    from PIL import Image

    problems, sizes = [], {}
    for p in files:
        try:
            with Image.open(p) as im:
                im.load()  # decodes every byte: a truncated file raises here, not silently greys
                sizes.setdefault(im.size, []).append(p.name)
        except Exception as exc:  # Pillow raises OSError, SyntaxError, ValueError by format
            problems.append(f"{p}: not a complete image ({type(exc).__name__}: {exc})")
    if len(sizes) > 1:
        problems.append("the photographs differ in size: " + "; ".join(
            f"{w} x {h}: {', '.join(names[:3])}{' ...' if len(names) > 3 else ''}" for (w, h), names in sizes.items()))
    if len(files) < at_least:
        problems.append(f"{len(files)} image(s); the advisor needs at least {at_least} in turntable order")
    if problems:
        raise ConfigError(problems)


def _prepare(images: list[Path], steps, folder: Path) -> list[str]:
    from harness.pipeline.preprocess import preprocess_file

    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    names = [view_name(k) for k in range(len(images))]
    for src, name in zip(images, names):
        preprocess_file(src, folder / name, steps)
    return names


def pair_statistics(images: list[Path], steps, pairs: list[tuple[int, int]], options: ReconstructionOptions,
                    work: Path, seed: int) -> tuple[list[int], list[tuple[int, int, int, int]]]:
    """Features per image and ``(i, j, putative, inliers)`` per pair after preprocessing."""
    names = _prepare(images, steps, work / "images")
    database = work / "database.db"
    database.unlink(missing_ok=True)
    with redirect_native_stderr(work / "colmap.log"):
        extract(database, work / "images", names, options)  # each image's features alone: any threads
        # One matching thread, as the sweeps match by default: pairs matched concurrently are not
        # promised to reproduce (once 246 putative matches instead of 514 for one pair).
        match_pairs(database, [(names[i], names[j]) for i, j in pairs], work / "pairs.txt",
                    dataclasses.replace(options, num_threads=1), seed)
    _, features, counts = database_counts(database, pairs)
    return features, counts


def early_statistics(images: list[Path], steps, options: ReconstructionOptions, work: Path,
                     seed: int) -> tuple[dict, list]:
    """Mean features, putative matches, inliers and the two percentages of consecutive pairs,
    and the ``(i, i + 1, putative, inliers)`` counts they come from."""
    pairs = [(i, i + 1) for i in range(len(images) - 1)]
    features, counts = pair_statistics(images, steps, pairs, options, work, seed)
    s = summarise_pairs(features, counts, "s")
    return {k[2:]: v for k, v in s.items()}, counts


@dataclass
class Overlap:
    """Matches of view 0 with views 1..K relative to pair (0, 1)."""

    table: pd.DataFrame  # k, angle, putative, inliers, ratio
    prompt_k: int | None  # first k whose ratio is within or below the app's band
    last_safe_k: int | None  # last k whose ratio is still >= the band's lower edge
    consecutive_ok: bool  # every consecutive pair of the first images kept >= 50 % and enough inliers


@dataclass
class Advice:
    """What the advisor measured and recommends."""

    table: pd.DataFrame
    pick: Candidate | None
    highest: Candidate | None
    overlap: Overlap | None
    n_first: int
    seconds: float
    files: list[Path] = field(default_factory=list)
    #: Whether the pick stands out from the runner-up beyond the pairs' spread (:func:`winner`).
    verdict: "Verdict | None" = None


@dataclass(frozen=True)
class Verdict:
    """The pick against the runner-up (the other setting with the most % inliers): their mean %
    inliers over the image pairs, the pairs' spread (the larger of the two settings' ranges) and
    whether the pick leads by more than that spread. ``clear`` is None with a single pair (no
    spread to judge by)."""

    runner_up: int | None
    margin_pp: float
    spread_pp: float
    clear: bool | None

    def text(self, labels: list[str]) -> str:
        if self.runner_up is None:
            return "only one setting measured: nothing to compare the pick with"
        what = (f"the pick's % inliers leads the runner-up {labels[self.runner_up]} by {self.margin_pp:+.1f} "
                f"percentage points")
        if self.clear is None:
            return f"cannot tell a clear winner: {what}, on one image pair (no spread between pairs to judge by)"
        if self.clear:
            return f"a clear winner: {what}, more than the pairs' spread of {self.spread_pp:.1f}"
        return (f"no clear winner: {what}, within the pairs' spread of {self.spread_pp:.1f}; any of the two "
                f"(and any setting within that spread) is as good on this evidence")


def pair_pct_inliers(counts: list[tuple[int, int, int, int]]) -> list[float]:
    """% inliers of each image pair ``(i, j, putative, inliers)`` (NaN where nothing matched)."""
    return [100.0 * inl / put if put else math.nan for _, _, put, inl in counts]


def winner(per_pair: list[list[float]], pick: int | None) -> Verdict | None:
    """:class:`Verdict` of setting ``pick`` among settings whose pairs' % inliers are ``per_pair``."""
    if pick is None:
        return None
    means = [float(np.nanmean(p)) if np.isfinite(p).any() else math.nan for p in map(np.asarray, per_pair)]
    others = [i for i, m in enumerate(means) if i != pick and math.isfinite(m)]
    if not others:
        return Verdict(None, math.nan, math.nan, None)
    r = max(others, key=lambda i: (means[i], -i))

    def spread(i):
        v = np.asarray(per_pair[i], float)
        v = v[np.isfinite(v)]
        return float(v.max() - v.min()) if len(v) > 1 else math.nan

    margin, sp = means[pick] - means[r], max(spread(pick), spread(r))
    if not math.isfinite(sp):
        return Verdict(r, margin, math.nan, None)
    return Verdict(r, margin, sp, bool(margin > sp))


def prompt_and_safe(ratios: list[tuple[int, float]], band: tuple[float, float] = PROMPT_BAND
                    ) -> tuple[int | None, int | None]:
    """The capture app's rule on the ratios ``(k, ratio)`` of pair (0, k) to pair (0, 1), in
    order of k: where it would prompt (the first k whose ratio is at or below the band's upper
    edge) and the last k still safe (every ratio up to it at or above the lower edge; a NaN ratio
    ends the run). None where there is none."""
    prompt = next((k for k, ratio in ratios if ratio <= band[1]), None)
    safe = None
    for k, ratio in ratios:
        if not ratio >= band[0]:
            break
        safe = k
    return prompt, safe


def overlap_check(images: list[Path], steps, options: ReconstructionOptions, work: Path, seed: int,
                  angle_step: float | None, min_inliers: int = 100, consecutive=None) -> Overlap:
    """Ratios of pair (0, k) to pair (0, 1) for k = 1..len(images) - 1 (see module docstring)."""
    pairs = [(0, k) for k in range(1, len(images))]
    _, counts = pair_statistics(images, steps, pairs, options, work, seed)
    ref = counts[0][2] if counts else 0
    rows = []
    for _, k, putative, inliers in counts:
        rows.append({"k": k, "angle_deg": k * angle_step if angle_step else math.nan, "putative": putative,
                     "inliers": inliers, "ratio": putative / ref if ref else math.nan})
    table = pd.DataFrame(rows)
    prompt, safe = prompt_and_safe([(r["k"], r["ratio"]) for r in rows])
    ok = True
    if consecutive:
        ok = all(inl >= min_inliers and (ref == 0 or put >= PROMPT_BAND[1] * ref)
                 for _, _, put, inl in consecutive)
    return Overlap(table, prompt, safe, ok)


def advise(images: list[Path], cands: list[Candidate], options: ReconstructionOptions, out: Path, *,
           n_first: int = 3, overlap_views: int = 6, angle_step: float | None = None, seed: int = 0,
           threads: int | None = None) -> Advice:
    """Try every candidate on the first ``n_first`` images and recommend one; write the files."""
    import dataclasses

    if n_first < 2:
        raise ConfigError([f"--first {n_first}: the advisor compares settings on at least 2 images"])
    if not cands:
        raise ConfigError(["no candidate settings"])
    check_images(images[:max(n_first, overlap_views + 1)])
    from harness.store.layout import claim

    threads = threads or os.cpu_count() or 1
    options = dataclasses.replace(options, num_threads=threads)
    out = claim(Path(out), "advice")
    work = out / "work"
    t_all = time.perf_counter()
    first = images[:n_first]
    rows, counts = [], []
    for i, c in enumerate(cands):
        t0 = time.perf_counter()
        s, pairs = early_statistics(first, c.steps, options, work / f"{i:03d}", seed)
        counts.append(pairs)
        per_pair = pair_pct_inliers(pairs)
        finite = [v for v in per_pair if math.isfinite(v)]
        rows.append({"setting": c.label, "value": c.value, **s,
                     "pct_inliers_pairs": "; ".join(f"{v:.2f}" for v in per_pair),
                     "pct_inliers_low": min(finite) if finite else math.nan,
                     "pct_inliers_high": max(finite) if finite else math.nan,
                     "seconds": time.perf_counter() - t0})
        logger.info("advise %s: %s", c.label, s)
    table = pd.DataFrame(rows)
    rule = compromise(table["pct_inliers"], table["pct_matched"], table["features"])
    table["imbalance"] = rule.imbalance
    table["inlier_peak"] = [i in rule.peaks for i in range(len(table))]
    pick = cands[rule.index] if rule.index is not None else None
    h = highest_inliers(table["pct_inliers"])
    highest = cands[h] if h is not None else None

    ov = None
    if overlap_views >= 2 and len(images) >= 3:
        steps = pick.steps if pick else ()
        k = min(overlap_views, len(images) - 1)
        consecutive = counts[rule.index] if pick is not None else None
        ov = overlap_check(images[:k + 1], steps, options, work / "overlap", seed, angle_step,
                           consecutive=consecutive)
    advice = Advice(table, pick, highest, ov, len(first), time.perf_counter() - t_all,
                    verdict=winner([pair_pct_inliers(c) for c in counts], rule.index))
    advice.files = _write(advice, out, angle_step)
    shutil.rmtree(work, ignore_errors=True)
    return advice


def _write(advice: Advice, out: Path, angle_step) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "advice.csv"]
    write_csv(files[0], advice.table)
    summary = {"n_first": advice.n_first, "seconds": advice.seconds,
               "pick": advice.pick.label if advice.pick else None,
               "pick_value": advice.pick.value if advice.pick else None,
               "highest_inliers": advice.highest.label if advice.highest else None,
               "verdict": verdict_json(advice),
               "settings": json.loads(advice.table.to_json(orient="records"))}
    if advice.overlap is not None:
        o = advice.overlap
        write_csv(out / "overlap.csv", o.table)
        files.append(out / "overlap.csv")
        summary["overlap"] = {
            "input_angle_step": angle_step, "prompt_k": o.prompt_k, "last_safe_k": o.last_safe_k,
            "consecutive_ok": o.consecutive_ok,
            "ratios": json.loads(o.table.to_json(orient="records"))}
    atomic_write_text(out / "advice.json", json.dumps(summary, indent=1, sort_keys=True, default=str))
    files.append(out / "advice.json")
    files += plot_advice(advice, out / "advice")
    return files


@styled
def plot_advice(advice: Advice, stem: Path) -> list[Path]:
    t = advice.table
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in t["value"])
    x = t["value"].astype(float).to_numpy() if numeric else np.arange(len(t))
    fig = new_figure((COLUMN_WIDTH_IN, 2.6))
    ax = fig.subplots()
    ax.plot(x, t["pct_matched"], "o-", label="% matched")
    low = (t["pct_inliers"] - t["pct_inliers_low"]).clip(lower=0).fillna(0)
    high = (t["pct_inliers_high"] - t["pct_inliers"]).clip(lower=0).fillna(0)
    ax.errorbar(x, t["pct_inliers"], yerr=[low, high], fmt="^-", capsize=2, elinewidth=0.6,
                label=f"% inliers (bars: range over the {advice.n_first - 1} pairs)")
    ax.set_ylabel(f"First {advice.n_first} images (%)")
    ax2 = ax.twinx()
    ax2.plot(x, t["features"], "s--", color="tab:green", label="mean features")
    ax2.set_ylabel("Mean extracted features")
    if advice.pick is not None:
        xi = x[[c == advice.pick.label for c in t["setting"]].index(True)]
        ax.axvline(xi, color="red", linewidth=0.8, linestyle=":", label="recommended")
    if not numeric:
        ax.set_xticks(x, [value_label(v) for v in t["value"]], rotation=30, ha="right")
    ax.set_xlabel("Setting")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.grid(True, linewidth=0.3, alpha=0.5)
    fig.tight_layout()
    # Below the axes: "best" sees only one of the twin axes and lands on the other's curve.
    fig.legend(h1 + h2, l1 + l2, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2, frameon=False)
    return save_figure(fig, stem)


def verdict_json(advice: Advice) -> dict | None:
    v = advice.verdict
    if v is None or advice.pick is None:
        return None
    labels = list(advice.table["setting"])
    return {"runner_up": labels[v.runner_up] if v.runner_up is not None else None, "margin_pp": v.margin_pp,
            "spread_pp": v.spread_pp, "clear_winner": v.clear, "text": v.text(labels)}


def format_advice(advice: Advice, angle_step=None) -> str:
    """The table and the verdicts as the command prints them."""
    t = advice.table
    lines = [f"{'setting':40s} {'features':>9s} {'putative':>9s} {'inliers':>8s} {'%matched':>9s} {'%inliers':>9s} "
             f"{'pairs range':>13s}"]
    for _, r in t.iterrows():
        mark = " <- recommended" if advice.pick and r["setting"] == advice.pick.label else (
            " (peak)" if r["inlier_peak"] else "")
        spread = (f"{r['pct_inliers_low']:.1f}-{r['pct_inliers_high']:.1f}"
                  if math.isfinite(r.get("pct_inliers_low", math.nan)) else "-")
        lines.append(f"{r['setting'][:40]:40s} {r['features']:9.0f} {r['putative']:9.0f} {r['inliers']:8.0f} "
                     f"{r['pct_matched']:9.1f} {r['pct_inliers']:9.1f} {spread:>13s}{mark}")
    none = ("none (no setting matched)" if not t["pct_inliers"].notna().any() else
            "none (the rule found no peak: % inliers is the same at every setting)")
    lines.append(f"recommended: {advice.pick.label if advice.pick else none}; "
                 f"highest % inliers: {advice.highest.label if advice.highest else '-'}; "
                 f"{len(t)} settings on {advice.n_first} images ({advice.n_first - 1} pairs) in {advice.seconds:.1f} s")
    verdict = verdict_json(advice)
    if verdict is not None:
        lines.append(verdict["text"])
    o = advice.overlap
    if o is not None:
        unit = (lambda k: f"{k} x input step = {k * angle_step:g} deg") if angle_step else (lambda k: f"{k} x input step")
        lines.append("overlap (matches of view 0 with view k, relative to view 1): " + ", ".join(
            f"k={int(r.k)} {r.ratio:.0%}" for r in o.table.itertuples()))
        lines.append("consecutive views overlap enough" if o.consecutive_ok else
                     "WARNING: consecutive views overlap too little (under 100 inliers or 50 % of the reference)")
        if o.prompt_k is not None:
            lines.append(f"the capture app would have prompted for the next photo at {unit(o.prompt_k)}")
        else:
            lines.append(f"matches stayed above 50 % up to {unit(int(o.table.k.max()))}: a larger step is likely safe")
        if o.last_safe_k is not None:
            lines.append(f"largest step with matches >= 30 % of the reference: {unit(o.last_safe_k)}")
    return "\n".join(lines)
