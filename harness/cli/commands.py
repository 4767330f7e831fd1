"""harness: run an image-preprocessing study for photogrammetry as one experiment.

Expand a sweep file's grid, render the ground-truth turntable scenes, apply the sensor model and
the preprocessing, reconstruct with COLMAP, measure the percent length error, and write a tidy
table, the paper's figures and a recommended preprocessing. Exit status: 0 done (scientific
failures are rows of the table), 2 bad input (nothing written), 3 results folder busy, 1 a fault
of the machine or of harness (disk full, permission; rerun to resume), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from harness.errors import ConfigError, EnvironmentFault
from harness.store.layout import DEFAULT_RESULTS, Layout, default_cache, images_dir, json_safe
from harness.sweep.grid import Limits
from harness.sweep.parser import load_sweep

SWEEP_FILE_HELP = "sweep file (YAML): scene, capture, preprocess, reconstruction, seeds; see sweeps/"


def parse_args(argv=None) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="harness", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error instead of one line")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("sweep", help="run every cell of a sweep file into a results table")
    s.add_argument("file", type=Path, help=SWEEP_FILE_HELP)
    s.add_argument("--out", type=Path, help="results folder (default results/<name>)")
    s.add_argument("--cache", type=Path, help="stage cache (default results/.cache or $HARNESS_CACHE)")
    s.add_argument("--dry-run", action="store_true", help="print the cells and the work they imply; run nothing")
    _run_options(s)

    r = sub.add_parser("render", help="render a sweep's scenes (captures) alone")
    r.add_argument("file", type=Path, help=SWEEP_FILE_HELP)
    r.add_argument("--out", type=Path, help="stage cache to render into (default as for sweep)")
    r.add_argument("--photos", type=Path, metavar="DIR",
                   help="also write each capture's images to DIR/<capture> as a lab's camera would (IMG_0001.png "
                        "..., images only), with a targets file of the exact bar lengths: photographs for a "
                        "`type: photos` sweep")
    _set_option(r)
    _limit_options(r)

    m = sub.add_parser("measure", help="measure a COLMAP model against a render folder's ground truth, or "
                       "against a model of the true cameras")
    m.add_argument("model", type=Path, help="COLMAP model folder (cameras, images, points3D)")
    m.add_argument("--scene", type=Path, help="render folder with ground_truth.json")
    m.add_argument("--truth", type=Path, metavar="DIR", help="a COLMAP model of the true cameras (as COLMAP's "
                   "model comparer takes): pose errors, relative-pose AUC and the baselines' Eq. 6")
    m.add_argument("--units", choices=("m", "cm", "mm"), default="m", help="the truth model's units (default m)")
    m.add_argument("--alignment", choices=("least_squares", "robust"), default="least_squares",
                   help="how the model's camera centres are aligned to the true ones (default least_squares)")
    m.add_argument("--reference", default=None,
                   help="length the model is scaled to (default: the subject's own, the cuboid's y1)")
    m.add_argument("--dense", type=Path, default=None, metavar="PLY",
                   help="also measure this dense cloud in the model's frame (a cell's dense.ply, or another "
                        "tool's PLY such as COLMAP's fused.ply): the dense_* columns")
    m.add_argument("--subject", metavar="MODULE:CLASS",
                   help="your own subject's class, for a render folder made with it (the folder's record is "
                        "compared with it; harness imports no module a data file names)")
    m.add_argument("--json", action="store_true", help="print one JSON object keyed by table column")
    m.add_argument("--force", action="store_true",
                   help="measure even a model whose points and cameras are far from this render's (another scene's)")

    pl = sub.add_parser("plot", help="the paper's figures (PNG and PDF) from a results folder")
    pl.add_argument("results", type=Path, help="results folder written by `harness sweep`")
    pl.add_argument("--out", type=Path, help="figures folder (default RESULTS/figures, or figures-dense)")
    pl.add_argument("--points", choices=("sparse", "dense"), default="sparse",
                    help="plot the measurement on the sparse SfM points or on the dense stage's cloud")

    an = sub.add_parser("analyze", help="lowest-error setting, inlier peaks, compromise rule, "
                        "Spearman correlations: report.md and summary.json")
    an.add_argument("results", type=Path, help="results folder written by `harness sweep`")
    an.add_argument("--out", type=Path, help="analysis folder (default RESULTS/analysis, or analysis-dense)")
    an.add_argument("--points", choices=("sparse", "dense"), default="sparse",
                    help="rank by the measurement on the sparse SfM points or on the dense stage's cloud")

    ad = sub.add_parser("advise", help="recommend a preprocessing from the first few images, no mapping")
    ad.add_argument("settings", type=Path, help="a folder of your photographs in turntable order (the "
                    "candidates are the shipped CLAHE grid), or a sweep file whose preprocess grid lists the "
                    "candidates (its scene is rendered unless --images is given)")
    ad.add_argument("--images", type=Path, help="folder of your own photographs in turntable order")
    ad.add_argument("--first", type=int, default=3, help="images the candidates are compared on (default 3)")
    ad.add_argument("--overlap-views", type=int, default=6,
                    help="views matched against view 0 for the overlap check (default 6; 0 skips it)")
    ad.add_argument("--angle-step", type=float, help="degrees between your photos (sweep mode: the sweep's)")
    ad.add_argument("--seed", type=int, help="capture seed (default the sweep's first) and RANSAC seed")
    ad.add_argument("--threads", type=int, help="SIFT extraction threads (default every core); matching runs on "
                    "one thread, so the advice is the same on every run")
    ad.add_argument("--out", type=Path, help="output folder (default results/<name>/advice)")
    ad.add_argument("--cache", type=Path, help="stage cache for renders (sweep mode)")
    _set_option(ad)

    st = sub.add_parser("study", help="agreement study: run a preprocessing sweep and the advisor on "
                        "each seed, and say whether the advisor picks the lowest-error setting")
    st.add_argument("file", type=Path, help=SWEEP_FILE_HELP + " (one swept preprocessing parameter)")
    st.add_argument("--out", type=Path, help="results folder (default results/<name>)")
    st.add_argument("--cache", type=Path, help="stage cache (default results/.cache or $HARNESS_CACHE)")
    _run_options(st)

    cp = sub.add_parser("capture", help="the capture assistant: keyframes from a camera, a video or a folder "
                        "of frames, one revolution, with warnings about poor conditions")
    cp.add_argument("source", help="camera index (0, 1, ...), a video file, or a folder of frames in order")
    cp.add_argument("--out", type=Path, required=True, help="output folder (keyframes/, capture.csv, capture.json)")
    cp.add_argument("--threshold", type=float,
                    help="take the next photo when matches fall to this fraction of the count just after the "
                         "last one (default 0.4, the middle of the paper's 30-50 %% band)")
    cp.add_argument("--max-frames", type=int, help="stop after this many frames")
    cp.add_argument("--fps", type=float, help="frames per second of a folder (or to override a video's)")
    cp.add_argument("--degrees-per-frame", type=float,
                    help="turntable rotation between frames (a folder's step, or speed / frame rate): "
                         "reports the implied angle step")
    cp.add_argument("--rpm", type=float, help="turntable speed in revolutions per minute (with the video's or "
                    "--fps frame rate: the degrees per frame)")
    cp.add_argument("--candidates", type=Path, help="sweep file whose preprocess grid the advisor tries on the "
                    "first pair (default the shipped CLAHE grid)")
    cp.add_argument("--apply", action="store_true", help="also write the keyframes with the advisor's pick")
    cp.add_argument("--exposure", type=float, help="camera exposure (VideoCapture CAP_PROP_EXPOSURE)")
    cp.add_argument("--gain", type=float, help="camera gain (CAP_PROP_GAIN)")
    cp.add_argument("--white-balance", type=float, help="camera white balance in kelvin (CAP_PROP_WB_TEMPERATURE)")
    cp.add_argument("--serve", type=int, metavar="PORT", help="a live web page on http://127.0.0.1:PORT/ (the latest "
                    "frame with its matches, the ratio trace, kept frames, warnings)")
    cp.add_argument("--linger", type=float, metavar="SECONDS",
                    help="with --serve: keep the page up this long after the capture (default until Ctrl-C)")

    tr = sub.add_parser("truth", help="make a truth model (COLMAP text) from another format of calibrated cameras")
    tr.add_argument("format", choices=("middlebury",), help="middlebury: a *_par.txt (name, K, R, t per line)")
    tr.add_argument("file", type=Path, help="the calibration file")
    tr.add_argument("--out", type=Path, required=True, help="a new or empty folder for the COLMAP text model")
    tr.add_argument("--size", type=int, nargs=2, metavar=("WIDTH", "HEIGHT"),
                    help="image size (default: the first photograph's, beside the file)")

    tg = sub.add_parser("targets", help="check a targets file, or print its markers as a sheet at true scale")
    tg.add_argument("action", choices=("check", "print"), help="check: validate and list it; print: the sheet")
    tg.add_argument("file", type=Path, help="targets file (YAML: dictionary, markers, bars, reference)")
    tg.add_argument("--out", type=Path, help="with print: the sheet, .pdf (every page) or .png (the first)")
    tg.add_argument("--paper", choices=("a4", "letter"), default="a4", help="paper size (default a4)")
    tg.add_argument("--dpi", type=int, default=600, help="with a .png sheet: dots per inch (default 600)")

    ca = sub.add_parser("cache", help="what the stage cache holds, or clear it")
    ca.add_argument("action", choices=("info", "clear"), help="info: entries and sizes; clear: delete")
    ca.add_argument("--cache", type=Path, help="stage cache (default results/.cache or $HARNESS_CACHE)")
    ca.add_argument("--kind", action="append", help="with clear: only this folder (renders, captures, "
                    "preprocessed, features, matches, locks); repeatable")
    return p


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


def _options(args):
    from harness.engine.schedule import Options

    return Options(jobs=args.jobs, backend=args.backend, scheduler=args.scheduler,
                   cell_timeout=args.cell_timeout, overwrite=args.overwrite,
                   retry_failed=args.retry_failed, progress=not args.no_progress)


def _limits(args) -> Limits:
    problems = [f"--{flag.replace('_', '-')} {getattr(args, flag)}: expected an integer >= 1"
                for flag in ("max_cells", "max_views") if getattr(args, flag) < 1]
    if problems:
        raise ConfigError(problems)
    return Limits(max_cells=args.max_cells, max_views=args.max_views)


def _load(args, path: Path):
    sweep = load_sweep(path, getattr(args, "set", None), _limits(args) if hasattr(args, "max_cells") else None)
    from harness.analysis.advise import check_images
    from harness.subjects import get_subject

    for scene in dict.fromkeys(c.config.scene for c in sweep.cells):  # once here, not in every worker
        files = get_subject(scene.type).input_files(scene)
        if files:
            check_images(files, at_least=1)
    return sweep


def _check_machine(sweep, opts) -> None:
    """Refuse, before any work, what this machine cannot run: the dense stage's PatchMatch, or
    SIFT on ``reconstruction.device: cuda``, without CUDA (on a Dask cluster the workers'
    machines decide, not this one). A bad ``HARNESS_PIN`` is refused here too, before any folder
    is written."""
    from harness.machine import pin_level

    pin_level()
    if opts.backend == "dask":
        return
    from harness.pipeline import dense, reconstruct

    needs = []  # (what the sweep asks for, what to use instead, the probe that says it can run)
    if any(c.config.reconstruction.device == "cuda" for c in sweep.cells):
        needs.append(("reconstruction.device: 'cuda'", "`device: auto` uses one where it can and the CPU elsewhere",
                      reconstruct.cuda_available))
    if any(c.config.dense.enabled and c.config.dense.backend == "patchmatch" for c in sweep.cells):
        needs.append(("dense.backend: 'patchmatch'", "`backend: auto` uses PatchMatch where it can and SGBM elsewhere",
                      dense.patchmatch_available))
    for what, instead, available in needs:
        if not available():
            raise ConfigError([f"{sweep.source}: {what} needs pycolmap built with CUDA and a CUDA device, and this "
                               f"machine has neither (pip install pycolmap-cuda12 replaces pycolmap); {instead}"])


def cmd_sweep(args) -> int:
    from harness.engine.results import axis_column, plan
    from harness.engine.schedule import run_sweep, summary

    sweep = _load(args, args.file)
    opts = _options(args)  # checked before a dry run too
    _check_machine(sweep, opts)
    out = args.out or DEFAULT_RESULTS / sweep.name
    layout = Layout(out, args.cache or default_cache())
    if args.dry_run:
        print(f"sweep {sweep.name}: {len(sweep.cells)} cells, rig {sweep.cells[0].config.rig}")
        for axis in sweep.axes:
            print(f"  axis {axis.path}: {list(axis.values)}")
        print(f"  seeds: {list(sweep.seeds)}")
        for cell in sweep.cells:
            vals = ", ".join(f"{k}={v}" for k, v in cell.axis_values)
            print(f"  {cell.cell_id}  seed={cell.config.seed}  views={cell.config.capture.n_views}  {vals}")
        w = plan(sweep)
        print(f"work: {w.renders} view renders, {w.captures} captures, {w.preprocessed} preprocessed "
              f"image sets, {w.reconstructions} reconstructions (extraction, matching, mapping)")
        print(f"results would go to {layout.results}")
        return 0
    outcome = run_sweep(sweep, layout, opts)
    df = outcome.table
    print(f"{sweep.name}: {summary(outcome)}; table: {layout.table}")
    cols = [c for c in ("cell_id", "status", "failure_stage", "registered", "n_views",
                        "first3_pct_inliers", "mean_abs_pct_error") if c in df.columns]
    axes = [axis_column(a.path) for a in sweep.axes if axis_column(a.path) in df.columns]
    print(df[["seed"] + axes + cols[1:]].to_string(index=False))
    return 0


def cmd_render(args) -> int:
    from harness.render.capture import capture_key, export_destinations, export_photos, make_capture
    from harness.store.layout import claim

    sweep = _load(args, args.file)
    captures = list(dict.fromkeys((c.config.scene, c.config.capture, c.config.seed) for c in sweep.cells))
    photos = None
    if args.photos:  # every check before any folder is made or any view rendered
        photos = claim(args.photos, "photos", create=False)
        taken = [p for key in captures for p in export_destinations(photos, capture_key(*key)) if os.path.lexists(p)]
        if taken:
            raise ConfigError([f"{taken[0]}: exists ({len(taken)} exported file(s) or folder(s) in {photos} would be "
                               f"replaced); harness never overwrites exported photographs or their targets file "
                               f"(your bar lengths may be in it): remove them or give another --photos folder"])
    layout = Layout(DEFAULT_RESULTS / sweep.name, claim(args.out or default_cache(), "cache"))
    if photos is not None:
        claim(photos, "photos")
    for scene, capture, seed in captures:
        result = make_capture(layout, scene, capture, seed)
        print(f"{result.path}  ({result.n_views} views, {result.rendered} rendered, "
              f"{result.seconds_render:.1f} s)")
        if photos is not None:
            folder = export_photos(result.path, photos / result.path.name)
            print(f"  photographs: {folder} (true cameras in {folder.name}-truth/, in mm)")
    return 0


def cmd_targets(args) -> int:
    from harness.targets.spec import load_targets

    targets = load_targets(args.file)
    if args.action == "check":
        print(f"{args.file}: {targets.dictionary}, {len(targets.markers)} markers, {len(targets.bars)} bars "
              f"(reference {targets.reference})")
        for b in targets.bars:
            length = f"{b.length_mm:g} mm" if b.length_mm is not None else "exact in a render (no length_mm)"
            print(f"  bar {b.name}: marker {b.start} -> {b.end}, {length}")
        return 0
    if args.out is None:
        raise ConfigError(["targets print: --out SHEET.pdf (or .png) is required"])
    if args.out.suffix.lower() not in (".pdf", ".png"):
        raise ConfigError([f"--out {args.out}: expected a .pdf or .png file"])
    if not 72 <= args.dpi <= 2400:
        raise ConfigError([f"--dpi {args.dpi}: expected 72 to 2400"])
    if args.out.is_dir():
        raise ConfigError([f"--out {args.out}: is a folder; expected the sheet's file name (.pdf or .png)"])
    if not args.out.parent.is_dir():
        raise ConfigError([f"--out {args.out}: no folder {args.out.parent} to write the sheet into"])
    from harness.targets.sheet import print_sheet

    pages = print_sheet(targets, args.out, args.file.stem, args.paper, args.dpi)
    print(f"{args.out}: {pages} page(s) at true scale on {args.paper}; print at 100 %, check the 50 mm line")
    return 0


def cmd_truth(args) -> int:
    from harness.truth.cameras import import_middlebury, read_truth

    out = Path(args.out)
    if args.size and not all(1 <= v <= 100_000 for v in args.size):
        raise ConfigError([f"--size {args.size[0]} {args.size[1]}: expected a width and height in pixels, 1 to 100000"])
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError([f"--out {out}: exists and is not an empty folder; harness writes a truth model only "
                           f"into a new or empty one"])
    import_middlebury(args.file, out, tuple(args.size) if args.size else None)
    truth = read_truth(out, "m")
    print(f"{out}: {len(truth.names)} calibrated cameras ({len(set(truth.cameras))} distinct) as a COLMAP text "
          f"model; in metres as Middlebury's are: scene.truth: {{model: {out}, units: m}}")
    return 0


def cmd_measure(args) -> int:
    from harness.pipeline.measure import main as measure

    if (args.scene is None) == (args.truth is None):
        raise ConfigError(["harness measure: give --scene RENDER_DIR or --truth MODEL_DIR (one of them)"])
    if args.truth is not None:
        from harness.pipeline.measure import provenance
        from harness.render.capture import photo_sources
        from harness.store.colmap import load_model
        from harness.truth.accuracy import measure_poses
        from harness.truth.cameras import read_truth

        # A cell's model names its views view_NNN.png; its capture says which photograph each is.
        origin = provenance(args.model) or {}
        names = photo_sources(Path(origin["render_dir"])) if isinstance(origin.get("render_dir"), str) else {}
        row = measure_poses(load_model(args.model), read_truth(args.truth, args.units), names, args.alignment)
        if not row["pose_alignment_cameras"] or row["pose_alignment_cameras"] < 3:
            raise ConfigError([f"{args.model}: fewer than 3 of its images are in {args.truth} (matched by file "
                               f"name); nothing to align"])
        _print_row(row, args.json)
        return 0

    subject = None
    if args.subject is not None:
        from harness.subjects import SubjectError, get_subject

        try:
            subject = get_subject(args.subject)  # named by the user on the command line
        except SubjectError as exc:
            raise ConfigError([f"--subject {args.subject}: {exc}"]) from None
    row = measure(args.model, args.scene, args.reference, force=args.force, dense_cloud=args.dense, subject=subject)
    _print_row(row, args.json)
    return 0


def _print_row(row: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(json_safe(row), sort_keys=True))
    else:
        for k, v in row.items():
            print(f"{k:32s} {v}")


def cmd_plot(args) -> int:
    from harness.analysis.load import load_results
    from harness.analysis.plot import plot_results

    results = load_results(args.results, args.points)
    files = plot_results(results, args.out or results.directory / (
        "figures" if args.points == "sparse" else f"figures-{args.points}"))
    if not files:
        print(f"{args.results}: the sweep has no swept axis; nothing to plot", file=sys.stderr)
        return 1
    for f in files:
        print(f)
    return 0


def cmd_analyze(args) -> int:
    from harness.analysis.report import analyze

    result = analyze(args.results, args.out, args.points)
    print(result.report.read_text())
    print(f"report: {result.report}\nsummary: {result.summary}")
    return 0


def cmd_advise(args) -> int:
    from harness.analysis.advise import advise, candidates, default_sweep, format_advice, list_images

    if args.first < 2:
        raise ConfigError([f"--first {args.first}: the advisor compares settings on at least 2 images"])
    if args.settings.is_dir():  # `harness advise photos/`: the photographs, the shipped grid
        if args.images:
            raise ConfigError([f"{args.settings}: is a folder; give either a folder of photographs or a "
                               f"sweep file with --images"])
        args.images = args.settings
        sweep = default_sweep()
    else:
        sweep = _load(args, args.settings)
    from harness.store.layout import claim

    first = sweep.cells[0].config
    seed = first.seed if args.seed is None else args.seed
    if args.images:
        images = list_images(args.images)
        angle_step = args.angle_step
        out = claim(args.out or DEFAULT_RESULTS / sweep.name / f"advice-{args.images.resolve().name}", "advice",
                    create=False)
    else:
        from harness.render.capture import make_capture

        out = claim(args.out or DEFAULT_RESULTS / sweep.name / "advice", "advice", create=False)
        layout = Layout(DEFAULT_RESULTS / sweep.name, claim(args.cache or default_cache(), "cache"))
        cap = make_capture(layout, first.scene, first.capture, seed)
        images = list_images(images_dir(cap.path))
        angle_step = args.angle_step or first.capture.angle_step
    advice = advise(images, candidates(sweep), first.reconstruction, out, n_first=args.first,
                    overlap_views=args.overlap_views, angle_step=angle_step, seed=seed, threads=args.threads)
    print(format_advice(advice, angle_step))
    print(f"written: {out}")
    return 0


def cmd_study(args) -> int:
    from harness.analysis.study import main as study

    sweep = _load(args, args.file)
    opts = _options(args)
    _check_machine(sweep, opts)
    layout = Layout(args.out or DEFAULT_RESULTS / sweep.name, args.cache or default_cache())
    result = study(sweep, layout, opts)
    print(result.report.read_text())
    print(f"report: {result.report}\nsummary: {result.summary}")
    return 0


def cmd_cache(args) -> int:
    from harness.store.cache import KINDS, clear, info

    root = args.cache or default_cache()
    if args.action == "info":
        total = 0
        rows = info(root)
        print(f"stage cache {root}")
        for row in rows:
            total += row["bytes"]
            print(f"  {row['kind']:13s} {row['entries']:7d} entries {row['bytes'] / 2**20:10.1f} MiB")
        print(f"  {'total':13s} {'':7s}         {total / 2**20:10.1f} MiB")
        return 0
    kinds = args.kind or list(KINDS)
    freed = clear(root, kinds)
    print(f"cleared {', '.join(kinds)} in {root}: {freed / 2**20:.1f} MiB freed")
    return 0


def cmd_capture(args) -> int:
    from harness.assistant.session import DEFAULT_THRESHOLD, AssistantOptions, run

    if args.max_frames is not None and args.max_frames < 1:
        raise ConfigError([f"--max-frames {args.max_frames}: expected at least 1"])
    if args.serve is not None and not 0 <= args.serve <= 65535:
        raise ConfigError([f"--serve {args.serve}: expected a port in 0-65535 (0: any free port)"])
    opts = AssistantOptions(threshold=args.threshold if args.threshold is not None else DEFAULT_THRESHOLD,
                          threshold_given=args.threshold is not None, max_frames=args.max_frames, fps=args.fps,
                          degrees_per_frame=args.degrees_per_frame, rpm=args.rpm, candidates=args.candidates, apply=args.apply,
                          exposure=args.exposure, gain=args.gain, white_balance=args.white_balance,
                          serve=args.serve, linger=args.linger)
    s = run(args.source, args.out, opts)
    step = f", implied angle step {s['implied_angle_step_deg']:.1f} degrees" if s["implied_angle_step_deg"] else ""
    print(f"capture: {s['keyframes']} keyframes of {s['frames_seen']} frames ({s['frames_per_second']:.1f} "
          f"frames/s){step}; threshold {s['threshold']:g} ({s['threshold_source']})")
    print(f"stopped: {s['stopped']}")
    if s["advice"] and s["advice"].get("pick"):
        print(f"advisor on the first pair: {s['advice']['pick']}")
    if s["warnings"]:
        print(f"{len(s['warnings'])} warnings, e.g. {'; '.join(s['warnings'][:3])} (capture.json)")
    print(f"written: {args.out}/capture.csv, capture.json, contact_sheet.png, keyframes/")
    return 0


COMMANDS = {"sweep": cmd_sweep, "render": cmd_render, "targets": cmd_targets, "measure": cmd_measure, "truth": cmd_truth,
            "plot": cmd_plot,
            "analyze": cmd_analyze, "advise": cmd_advise, "study": cmd_study, "capture": cmd_capture,
            "cache": cmd_cache}


def main(argv=None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    from harness.engine.schedule import SweepBusy

    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return 2
    except SweepBusy as exc:
        print(exc, file=sys.stderr)
        return 3
    except BrokenPipeError:  # `harness sweep --dry-run | head`: the reader left, nothing is wrong
        sys.stdout = open(os.devnull, "w")
        return 0
    except KeyboardInterrupt:
        print("harness: interrupted; finished cells are saved, rerun the same command to resume", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        if isinstance(exc, EnvironmentFault) or isinstance(exc, OSError):
            print(f"harness: {exc}\nnothing was recorded for the work that failed; fix the cause (free space, "
                  f"permissions) and rerun the same command to resume", file=sys.stderr)
        else:
            print(f"harness: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)",
                  file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
