"""The commands of ``harness``: one ``cmd_<name>(args) -> exit status`` each (see
:mod:`harness.cli`)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from harness.errors import ConfigError
from harness.store.layout import DEFAULT_RESULTS, Layout, default_cache, images_dir, json_safe
from harness.sweep.grid import Limits
from harness.sweep.parser import load_sweep


def _options(args):
    from harness.engine.schedule import Options

    return Options(jobs=args.jobs, backend=args.backend, scheduler=args.scheduler,
                   cell_timeout=args.cell_timeout, overwrite=args.overwrite,
                   retry_failed=args.retry_failed, progress=not (args.no_progress or args.quiet))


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
        from harness.engine.estimate import disk_lines, disk_need, estimate, missing_renders, recorded

        w, missing = plan(sweep), missing_renders(sweep, layout)
        to_render = sum(views for views, _ in missing.values())
        cached = f" ({w.renders - to_render} of them in the cache already)" if to_render < w.renders else ""
        print(f"work: {w.renders} view renders{cached}, {w.captures} captures, {w.preprocessed} preprocessed "
              f"image sets, {w.reconstructions} reconstructions (extraction, matching, mapping)")
        est = estimate(sweep, missing, opts.jobs, *recorded(layout.results.parent))
        print(f"estimated run time: about {_duration(est.seconds)}, from:")
        for line in est.lines:
            print(f"  {line}")
        for line in disk_lines(disk_need(sweep, layout, missing), layout)[0]:
            print(line)
        print(f"results would go to {layout.results}")
        return 0
    _warn_if_short(sweep, layout)
    if args.search:
        return _search(args, sweep, layout, opts)
    outcome = run_sweep(sweep, layout, opts)
    df = outcome.table
    if args.quiet:
        print(layout.table)
        return 0
    print(f"{sweep.name}: {summary(outcome)}; table: {layout.table}")
    cols = [c for c in ("cell_id", "status", "failure_stage", "registered", "n_views",
                        "first3_pct_inliers", "mean_abs_pct_error") if c in df.columns]
    axes = [axis_column(a.path) for a in sweep.axes if axis_column(a.path) in df.columns]
    print(df[["seed"] + axes + cols[1:]].to_string(index=False))
    return 0


def _warn_if_short(sweep, layout) -> None:
    """Say before a sweep starts when its estimated disk need exceeds the free space (it runs
    anyway: the estimate is rough, and a full disk stops it in a state a rerun resumes)."""
    from harness.engine.estimate import disk_lines, disk_need, missing_renders

    try:
        lines, fits = disk_lines(disk_need(sweep, layout, missing_renders(sweep, layout)), layout)
    except OSError:  # an estimate never stops a run: the run itself says what it cannot read or write
        return
    if not fits:
        print("harness: warning: " + "; ".join(lines), file=sys.stderr)


def _search(args, sweep, layout, opts) -> int:
    from harness.analysis.search import SEARCH_FILE, run_search

    if args.search == "tpe":
        return _search_tpe(args, sweep, layout, opts)
    race = run_search(sweep, layout, opts, first=args.search_first, budget=args.search_budget,
                      metric=_search_metric(args, sweep))
    if args.quiet:
        print(layout.table)
        return 0
    print(f"{sweep.name}: race {race.stop_reason} after {race.trial} of {len(sweep.seeds)} seeds, "
          f"{race.cells} of {len(sweep.cells)} cells; {len(race.alive)} setting(s) not shown worse than the best; "
          f"table: {layout.table}; rounds: {layout.results / SEARCH_FILE}")
    return 0


def _search_tpe(args, sweep, layout, opts) -> int:
    from harness.analysis.search import SEARCH_FILE
    from harness.analysis.tpe import run_tpe

    result = run_tpe(sweep, layout, opts, budget=args.search_budget, seed=args.search_seed,
                     metric=_search_metric(args, sweep))
    if args.quiet:
        print(layout.table)
        return 0
    n_seeds = len(sweep.seeds)
    measured = len(result.measured)
    print(f"{sweep.name}: TPE search {result.stop_reason} after {len(result.trials)} trials, {measured} of "
          f"{result.n_settings} settings on {n_seeds} seed(s) ({measured * n_seeds} of {len(sweep.cells)} cells); "
          f"lowest mean error: {_setting_name(sweep, result.best)}; table: {layout.table}; trials: "
          f"{layout.results / SEARCH_FILE}")
    return 0


def _search_metric(args, sweep) -> str:
    """The column a search compares: the sparse error, or the dense cloud's (``--search-points``;
    auto: dense where every cell runs the dense stage)."""
    from harness.analysis.load import ERROR

    points = args.search_points
    if points == "auto":
        points = "dense" if all(c.config.dense.enabled for c in sweep.cells) else "sparse"
    if points == "dense" and not all(c.config.dense.enabled for c in sweep.cells):
        raise ConfigError(["--search-points dense: the sweep does not run the dense stage on every cell "
                           "(dense: true)"])
    return f"dense_{ERROR}" if points == "dense" else ERROR


def _setting_name(sweep, setting) -> str:
    from harness.analysis.search import grid_settings

    if setting is None:
        return "none (every setting it ran failed)"
    return ", ".join(f"{k}={v}" for k, v in grid_settings(sweep)[0][setting]) or "(one setting)"


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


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
    from harness.analysis.report import plot_figures

    files = plot_figures(args.results, args.out, args.points)
    if not files:
        print(f"{args.results}: the sweep has no swept axis; nothing to plot", file=sys.stderr)
        return 1
    for f in files:
        print(f)
    return 0


def cmd_analyze(args) -> int:
    from harness.analysis.report import analyze, short_summary

    result = analyze(args.results, args.out, args.points)
    if not args.quiet:
        for line in short_summary(result.summary):
            print(line)
        print()
    print(f"report: {result.page or result.report}  (and {result.report.name}, {result.summary.name}, "
          f"figures/ beside it)")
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
        # Beside the photographs (not under a grid's name): photos/ -> photos-advice/.
        out = claim(args.out or args.images.resolve().parent / f"{args.images.resolve().name}-advice", "advice",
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
    if not args.quiet:
        print(format_advice(advice, angle_step))
    elif advice.pick is not None:
        print(f"recommended: {advice.pick.label}")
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
        rows = info(root)
        print(f"stage cache {root}")
        for row in rows:
            print(f"  {row['kind']:13s} {row['entries']:7d} entries {row['bytes'] / 2**20:10.1f} MiB")
        stored, linked = sum(r["stored"] for r in rows), sum(r["bytes"] - r["stored"] for r in rows)
        print(f"  {'total':13s} {'':7s}         {stored / 2**20:10.1f} MiB on disk"
              + (f" ({linked / 2**20:.1f} MiB above are hard links between kinds, counted once)" if linked else ""))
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
        print(f"advisor on the first pair: {s['advice']['pick']} ({s['advice'].get('verdict')}; the same rule as "
              f"`{s['advice'].get('same_as')}`)")
    for warning in s.get("capture_warnings", []):
        print(f"WARNING: {warning}")
    if s["warnings"]:
        print(f"{len(s['warnings'])} warnings, e.g. {'; '.join(s['warnings'][:3])} (capture.json)")
    print(f"written: {args.out}/capture.csv, capture.json, contact_sheet.png, keyframes/")
    return 0


def cmd_sweeps(args) -> int:
    from harness.shipped import shipped_dir, shipped_sweeps

    found = shipped_sweeps()
    width = max((len(n) for n in found), default=0)
    for name, about in found.items():
        print(f"{name:{width}s}  {about}")
    print(f"\n(in {shipped_dir('sweeps')}; run one with: harness sweep NAME; copy them to edit: harness init DIR)")
    return 0


def cmd_init(args) -> int:
    from harness.shipped import copy_shipped

    written = copy_shipped(args.folder)  # ConfigError: exit 2, nothing copied
    print(f"{args.folder}: {len(written)} files (sweeps/, scenes/, rigs/); run one with: "
          f"harness sweep {args.folder / 'sweeps' / 'quick.yaml'}")
    return 0


def cmd_schema(args) -> int:
    from harness.sweep.schema import schema_text

    sys.stdout.write(schema_text())
    return 0
