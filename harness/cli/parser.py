"""The command line's arguments: one ``_add_<command>`` per command, and the option groups
several commands share."""

from __future__ import annotations

import argparse
from pathlib import Path

from harness._version import __version__
from harness.sweep.grid import Limits

DESCRIPTION = """harness: run an image-preprocessing study for photogrammetry as one experiment.

Expand a sweep file's grid, render the ground-truth turntable scenes, apply the sensor model and
the preprocessing, reconstruct with COLMAP, measure the percent length error, and write a tidy
table, the paper's figures and a recommended preprocessing. Exit status: 0 done (scientific
failures are rows of the table), 2 bad input (nothing written), 3 results folder busy, 1 a fault
of the machine or of harness (disk full, permission; rerun to resume), 130 interrupted (Ctrl-C),
143 terminated (SIGTERM: kill, a batch scheduler's time limit); rerun to resume after either.
"""

SWEEP_FILE_HELP = ("sweep file (YAML: scene, capture, preprocess, reconstruction, seeds), or a shipped sweep's "
                   "name (harness sweeps lists them)")


def parse_args(argv=None) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="harness", description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"harness {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print only the files written and any error: no progress bar, tables or summaries")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error instead of one line")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _add_sweep(sub)
    _add_render(sub)
    _add_measure(sub)
    _add_plot(sub)
    _add_analyze(sub)
    _add_advise(sub)
    _add_study(sub)
    _add_evaluate(sub)
    _add_capture(sub)
    _add_truth(sub)
    _add_targets(sub)
    _add_cache(sub)
    _add_sweeps(sub)
    _add_init(sub)
    _add_schema(sub)
    return p


def _add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="run every cell of a sweep file into a results table")
    p.add_argument("file", type=Path, help=SWEEP_FILE_HELP)
    p.add_argument("--out", type=Path, help="results folder (default results/<name>)")
    p.add_argument("--cache", type=Path, help="stage cache (default results/.cache or $HARNESS_CACHE)")
    p.add_argument("--dry-run", action="store_true", help="print the cells and the work they imply; run nothing")
    p.add_argument("--search", choices=("race", "tpe"),
                   help="race: run every setting on the first seeds, then only the settings not shown worse than the "
                        "best (one-sided paired t, Holm, 5 %%) on each next seed, until one survives or the seeds run "
                        "out; tpe: Optuna's TPE sampler chooses which settings to run, each on every seed, until the "
                        "budget is spent (search.json beside the table)")
    p.add_argument("--search-first", type=int, default=2, metavar="N",
                   help="race: seeds every setting runs before the race's first test (default 2)")
    p.add_argument("--search-budget", type=int, metavar="CELLS",
                   help="the most cells the search may run (tpe: default half the grid's)")
    p.add_argument("--search-seed", type=int, default=0, metavar="N", help="tpe: the sampler's seed (default 0)")
    p.add_argument("--search-points", choices=("auto", "sparse", "dense"), default="auto",
                   help="the error a search compares: on the sparse points or on the dense cloud (default auto: dense "
                        "where every cell runs the dense stage, as the paper rig's printed cuboid is measured)")
    _run_options(p)


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="render a sweep's scenes (captures) alone")
    p.add_argument("file", type=Path, help=SWEEP_FILE_HELP)
    p.add_argument("--out", type=Path, help="stage cache to render into (default as for sweep)")
    p.add_argument("--photos", type=Path, metavar="DIR",
                   help="also write each capture's images to DIR/<capture> as a lab's camera would (IMG_0001.png "
                        "..., images only), with a targets file of the exact bar lengths: photographs for a "
                        "`type: photos` sweep")
    _set_option(p)
    _limit_options(p)


def _add_measure(sub) -> None:
    p = sub.add_parser("measure", help="measure a COLMAP model against a render folder's ground truth, or "
                       "against a model of the true cameras")
    p.add_argument("model", type=Path, help="COLMAP model folder (cameras, images, points3D)")
    p.add_argument("--scene", type=Path, help="render folder with ground_truth.json")
    p.add_argument("--truth", type=Path, metavar="DIR", help="a COLMAP model of the true cameras (as COLMAP's "
                   "model comparer takes): pose errors, relative-pose AUC and the baselines' Eq. 6")
    p.add_argument("--units", choices=("m", "cm", "mm"), default="m", help="the truth model's units (default m)")
    p.add_argument("--alignment", choices=("least_squares", "robust"), default="least_squares",
                   help="how the model's camera centres are aligned to the true ones (default least_squares)")
    p.add_argument("--reference", default=None,
                   help="length the model is scaled to (default: the subject's own, the cuboid's y1)")
    p.add_argument("--dense", type=Path, default=None, metavar="PLY",
                   help="also measure this dense cloud in the model's frame (a cell's dense.ply, or another "
                        "tool's PLY such as COLMAP's fused.ply): the dense_* columns")
    p.add_argument("--subject", metavar="MODULE:CLASS",
                   help="your own subject's class, for a render folder made with it (the folder's record is "
                        "compared with it; harness imports no module a data file names)")
    p.add_argument("--json", action="store_true", help="print one JSON object keyed by table column")
    p.add_argument("--force", action="store_true",
                   help="measure even a model whose points and cameras are far from this render's (another scene's)")


def _add_plot(sub) -> None:
    p = sub.add_parser("plot", help="the paper's figures (PNG and PDF) from a results folder")
    p.add_argument("results", type=Path, help="results folder written by `harness sweep`")
    p.add_argument("--out", type=Path, help="figures folder (default RESULTS/analysis/figures, or analysis-dense/figures: where analyze puts them)")
    p.add_argument("--points", choices=("sparse", "dense"), default="sparse",
                    help="plot the measurement on the sparse SfM points or on the dense stage's cloud")


def _add_analyze(sub) -> None:
    p = sub.add_parser("analyze", help="lowest-error setting, inlier peaks, compromise rule, "
                        "Spearman correlations: report.md and summary.json")
    p.add_argument("results", type=Path, help="results folder written by `harness sweep`")
    p.add_argument("--out", type=Path, help="analysis folder (default RESULTS/analysis, or analysis-dense)")
    p.add_argument("--points", choices=("sparse", "dense"), default="sparse",
                    help="rank by the measurement on the sparse SfM points or on the dense stage's cloud")


def _add_advise(sub) -> None:
    p = sub.add_parser("advise", help="recommend a preprocessing from the first few images, no mapping")
    p.add_argument("settings", type=Path, help="a folder of your photographs in turntable order (the "
                    "candidates are the shipped CLAHE grid), or a sweep file whose preprocess grid lists the "
                    "candidates (its scene is rendered unless --images is given)")
    p.add_argument("--images", type=Path, help="folder of your own photographs in turntable order")
    p.add_argument("--first", type=int, default=3, help="images the candidates are compared on (default 3)")
    p.add_argument("--overlap-views", type=int, default=6,
                    help="views matched against view 0 for the overlap check (default 6; 0 skips it)")
    p.add_argument("--angle-step", type=float, help="degrees between your photos (sweep mode: the sweep's)")
    p.add_argument("--seed", type=int, help="capture seed (default the sweep's first) and RANSAC seed")
    p.add_argument("--threads", type=int, help="SIFT extraction threads (default every core); matching runs on "
                    "one thread, so the advice is the same on every run")
    p.add_argument("--out", type=Path, help="output folder (default: beside the photographs, PHOTOS-advice/; "
                    "for a rendered sweep results/<name>/advice)")
    p.add_argument("--cache", type=Path, help="stage cache for renders (sweep mode)")
    _set_option(p)


def _add_study(sub) -> None:
    p = sub.add_parser("study", help="agreement study: run a preprocessing sweep and the advisor on "
                        "each seed, and say whether the advisor picks the lowest-error setting")
    p.add_argument("file", type=Path, help=SWEEP_FILE_HELP + " (one swept preprocessing parameter)")
    p.add_argument("--out", type=Path, help="results folder (default results/<name>)")
    p.add_argument("--cache", type=Path, help="stage cache (default results/.cache or $HARNESS_CACHE)")
    _run_options(p)


def _add_capture(sub) -> None:
    p = sub.add_parser("capture", help="the capture assistant: keyframes from a camera, a video or a folder "
                        "of frames, one revolution, with warnings about poor conditions")
    p.add_argument("source", help="camera index (0, 1, ...), a video file, or a folder of frames in order")
    p.add_argument("--out", type=Path, required=True, help="output folder (keyframes/, capture.csv, capture.json)")
    p.add_argument("--threshold", type=float,
                    help="take the next photo when matches fall to this fraction of the count just after the "
                         "last one (default 0.4, the middle of the paper's 30-50 %% band)")
    p.add_argument("--max-frames", type=int, help="stop after this many frames")
    p.add_argument("--fps", type=float, help="frames per second of a folder (or to override a video's)")
    p.add_argument("--degrees-per-frame", type=float,
                    help="turntable rotation between frames (a folder's step, or speed / frame rate): "
                         "reports the implied angle step")
    p.add_argument("--rpm", type=float, help="turntable speed in revolutions per minute (with the video's or "
                    "--fps frame rate: the degrees per frame)")
    p.add_argument("--candidates", type=Path, help="sweep file whose preprocess grid the advisor tries on the "
                    "first pair (default the shipped CLAHE grid)")
    p.add_argument("--apply", action="store_true", help="also write the keyframes with the advisor's pick")
    p.add_argument("--exposure", type=float, help="camera exposure (VideoCapture CAP_PROP_EXPOSURE)")
    p.add_argument("--gain", type=float, help="camera gain (CAP_PROP_GAIN)")
    p.add_argument("--white-balance", type=float, help="camera white balance in kelvin (CAP_PROP_WB_TEMPERATURE)")
    p.add_argument("--serve", type=int, metavar="PORT", help="a live web page on http://127.0.0.1:PORT/ (the latest "
                    "frame with its matches, the ratio trace, kept frames, warnings)")
    p.add_argument("--linger", type=float, metavar="SECONDS",
                    help="with --serve: keep the page up this long after the capture (default until Ctrl-C)")


def _add_truth(sub) -> None:
    p = sub.add_parser("truth", help="make a truth model (COLMAP text) from another format of calibrated cameras")
    p.add_argument("format", choices=("middlebury",), help="middlebury: a *_par.txt (name, K, R, t per line)")
    p.add_argument("file", type=Path, help="the calibration file")
    p.add_argument("--out", type=Path, required=True, help="a new or empty folder for the COLMAP text model")
    p.add_argument("--size", type=int, nargs=2, metavar=("WIDTH", "HEIGHT"),
                    help="image size (default: the first photograph's, beside the file)")


def _add_targets(sub) -> None:
    p = sub.add_parser("targets", help="check a targets file, or print its markers as a sheet at true scale")
    p.add_argument("action", choices=("check", "print"), help="check: validate and list it; print: the sheet")
    p.add_argument("file", type=Path, help="targets file (YAML: dictionary, markers, bars, reference)")
    p.add_argument("--out", type=Path, help="with print: the sheet, .pdf (every page) or .png (the first)")
    p.add_argument("--paper", choices=("a4", "letter"), default="a4", help="paper size (default a4)")
    p.add_argument("--dpi", type=int, default=600, help="with a .png sheet: dots per inch (default 600)")


def _add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="what several sweeps say together: early rules out of sample, searches "
                       "replayed, the paper's rule pooled")
    from harness.cli.evaluate import KINDS

    p.add_argument("kind", choices=KINDS,
                   help="rules: every early rule scored by regret, and chosen out of sample (leave one sweep, one "
                   "subject out) against the paper's; race / tpe: the search replayed on each full grid, its cells "
                   "and whether its pick is in the grid's equivalence set; agreement: how often the paper's rule "
                   "picks each seed's lowest error")
    p.add_argument("paths", nargs="+", type=Path, metavar="PATH",
                   help="results folders (agreement: the analyses, summary.json or the folder holding it)")
    p.add_argument("--out", type=Path, help="also write the Markdown here (and the numbers as JSON beside it)")
    p.add_argument("--first", type=int, default=2, help="race: trials every setting runs before the first test "
                   "(default 2)")


def _add_cache(sub) -> None:
    p = sub.add_parser("cache", help="what the stage cache holds, or clear it")
    p.add_argument("action", choices=("info", "clear"), help="info: entries and sizes; clear: delete")
    p.add_argument("--cache", type=Path, help="stage cache (default results/.cache or $HARNESS_CACHE)")
    p.add_argument("--kind", action="append", help="with clear: only this folder (renders, captures, views, "
                    "preprocessed, features, matches, dense, locks); repeatable")


def _set_option(p) -> None:
    p.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override the sweep file, e.g. --set capture.resolution=[640,480] --set seeds=[0] "
                   "(the results folder keeps the overridden sweep)")


def _limit_options(p) -> None:
    d = Limits()
    p.add_argument("--max-cells", type=int, default=d.max_cells,
                   help=f"refuse a grid of more cells (default {d.max_cells})")
    p.add_argument("--max-views", type=int, default=d.max_views,
                   help=f"refuse an angle step of more views per revolution (default {d.max_views})")


def _run_options(p) -> None:
    _set_option(p)
    _limit_options(p)
    p.add_argument("--jobs", "-j", type=int, default=1, help="cells in parallel processes (default 1)")
    p.add_argument("--backend", choices=("local", "dask"), default="local",
                   help="local: this machine (default); dask: an existing distributed cluster")
    p.add_argument("--scheduler", help="Dask scheduler address for --backend dask, e.g. tcp://host:8786")
    p.add_argument("--cell-timeout", type=float, metavar="SECONDS",
                   help="kill a cell that runs longer and record it as failed at stage 'timeout'")
    p.add_argument("--overwrite", action="store_true",
                   help="discard every cell's record (and results of another configuration) and rerun")
    p.add_argument("--retry-failed", action="store_true", help="rerun the cells recorded as failed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_sweeps(sub) -> None:
    sub.add_parser("sweeps", help="list the shipped sweeps (run one by name: harness sweep quick)")


def _add_init(sub) -> None:
    p = sub.add_parser("init", help="copy the shipped sweeps, scene presets and rigs into a folder to edit")
    p.add_argument("folder", type=Path, help="where to write sweeps/, scenes/ and rigs/ (existing files are kept: "
                   "nothing is overwritten)")


def _add_schema(sub) -> None:
    sub.add_parser("schema", help="print the JSON Schema of sweep files (for an editor's YAML language server)")
