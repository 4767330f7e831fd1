"""harness: photogrammetry image-preprocessing studies as reproducible experiments.

A cell's stages are run in order by :mod:`harness.engine.cell`: :mod:`harness.sweep` (sweep
files, into :mod:`harness.options`) -> :mod:`harness.render` (a :mod:`harness.subjects` subject
on the rig, rendered, with the sensor model and ground truth; or photographs) ->
:mod:`harness.pipeline` (preprocess, reconstruct with pycolmap, feature and match statistics,
dense, measure). :mod:`harness.engine.schedule` runs the cells, :mod:`harness.engine.results`
writes the table, :mod:`harness.analysis` reads it. The subpackages are layers that import
only downward (tests/test_architecture.py).

From Python (a notebook), the front door is four functions::

    import harness
    outcome = harness.run_sweep("quick", out="results/quick", set=["seeds=[0]"])
    r = harness.load_results("results/quick")
    r.table          # the results table (pandas), one row per cell and seed
    r.axes           # the swept parameters, with their table columns and values
    harness.plot("results/quick")       # the paper's figures; harness.analyze: report and summary
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path

from ._version import __version__  # noqa: E402

logger = logging.getLogger("harness")
logger.addHandler(logging.NullHandler())

from harness.errors import ConfigError, EnvironmentFault, ReproducibilityWarning  # noqa: E402 (light: no heavy imports)

# Importing harness changes nothing in the process (a notebook imports numpy first): the command
# line and the worker processes pin OpenBLAS's kernels before they load numpy
# (harness.machine.pin_blas), and every row records the kernels that really ran (blas_coretype).

__all__ = ["__version__", "ConfigError", "EnvironmentFault", "ReproducibilityWarning", "analyze", "load_results", "plot",
           "run_sweep"]


def load_results(directory: str | Path):
    """A results folder written by ``harness sweep``: a :class:`harness.analysis.load.Results` with
    ``.table`` (pandas DataFrame), ``.sweep`` (the parsed sweep) and ``.axes`` (swept parameters).
    Raises :class:`harness.errors.ConfigError` when the folder is not one."""
    from harness.analysis.load import load_results as _load

    return _load(Path(directory))


def run_sweep(sweep: str | Path | Mapping, out: str | Path | None = None, cache: str | Path | None = None,
              set: list[str] | tuple[str, ...] = (), **options):
    """Run (or resume) a sweep, as ``harness sweep`` does (with ``jobs=1`` in this process, whose
    OpenBLAS kernels the rows record; see the Python guide); return its
    :class:`harness.engine.schedule.Outcome` (``.table`` is the results table).

    ``sweep`` is a sweep file's path, a shipped sweep's name (``"quick"``) or a sweep document
    as a dict (what ``yaml.safe_load`` gives; its relative paths are read from the current
    folder). ``out`` defaults to ``results/<name>``, ``cache`` to ``results/.cache`` (or
    ``$HARNESS_CACHE``); ``set`` holds ``KEY.PATH=VALUE`` overrides; ``options`` are those of
    :class:`harness.engine.schedule.Options` (``jobs``, ``cell_timeout``, ``overwrite``, ...).
    """
    from harness.engine.schedule import Options
    from harness.engine.schedule import run_sweep as _run
    from harness.store.layout import DEFAULT_RESULTS, Layout, default_cache
    from harness.sweep.overrides import apply_overrides
    from harness.sweep.parser import load_sweep, parse_sweep

    if isinstance(sweep, Mapping):
        document = apply_overrides(dict(sweep), list(set)) if set else dict(sweep)
        parsed = parse_sweep(document, source="<dict>", base=Path.cwd())
    else:
        parsed = load_sweep(sweep, list(set))
    layout = Layout(Path(out) if out else DEFAULT_RESULTS / parsed.name, Path(cache) if cache else default_cache())
    return _run(parsed, layout, Options(**{"progress": False, **options}))


def analyze(results: str | Path, out: str | Path | None = None, points: str = "sparse"):
    """What ``harness analyze`` does: ``report.md``, ``summary.json`` and the figures of a results
    folder (in ``RESULTS/analysis``, or ``out``); returns their paths
    (:class:`harness.analysis.report.Analysis`). ``points``: ``sparse`` or ``dense``."""
    from harness.analysis.report import analyze as _analyze

    return _analyze(Path(results), Path(out) if out else None, points)


def plot(results: str | Path, out: str | Path | None = None, points: str = "sparse") -> list[Path]:
    """What ``harness plot`` does: the paper's figures of a results folder, PNG and PDF, in
    ``RESULTS/analysis/figures`` (where ``analyze`` puts them; or ``out``); returns the files.
    The caller's matplotlib backend and style are left as they were, so a notebook shows the
    PNGs with its own tools."""
    from harness.analysis.report import plot_figures

    return plot_figures(Path(results), Path(out) if out else None, points)
