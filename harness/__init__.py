"""harness: photogrammetry image-preprocessing studies as reproducible experiments.

A cell's stages are run in order by :mod:`harness.engine.cell`: :mod:`harness.sweep` (sweep
files, into :mod:`harness.options`) -> :mod:`harness.render` (a :mod:`harness.subjects` subject
on the rig, rendered, with the sensor model and ground truth; or photographs) ->
:mod:`harness.pipeline` (preprocess, reconstruct with pycolmap, feature and match statistics,
dense, measure). :mod:`harness.engine.schedule` runs the cells, :mod:`harness.engine.results`
writes the table, :mod:`harness.analysis` reads it. The subpackages are layers that import
only downward (tests/test_architecture.py).

From Python (a notebook), the front door is two functions::

    import harness
    outcome = harness.run_sweep("sweeps/quick.yaml", out="results/quick", set=["seeds=[0]"])
    r = harness.load_results("results/quick")
    r.table          # the results table (pandas), one row per cell and seed
    r.axes           # the swept parameters, with their table columns and values
"""

from __future__ import annotations

import logging
from pathlib import Path

from ._version import __version__  # noqa: E402

logger = logging.getLogger("harness")
logger.addHandler(logging.NullHandler())

from harness.errors import ConfigError, EnvironmentFault, ReproducibilityWarning  # noqa: E402 (light: no heavy imports)
from harness.machine import pin_blas  # noqa: E402

# Before anything imports pycolmap or numpy: OpenBLAS reads its kernel choice once, when it is loaded.
pin_blas()

__all__ = ["__version__", "ConfigError", "EnvironmentFault", "ReproducibilityWarning", "load_results", "run_sweep"]


def load_results(directory: str | Path):
    """A results folder written by ``harness sweep``: a :class:`harness.analysis.load.Results` with
    ``.table`` (pandas DataFrame), ``.sweep`` (the parsed sweep) and ``.axes`` (swept parameters).
    Raises :class:`harness.errors.ConfigError` when the folder is not one."""
    from harness.analysis.load import load_results as _load

    return _load(Path(directory))


def run_sweep(sweep_file: str | Path, out: str | Path | None = None, cache: str | Path | None = None,
              set: list[str] | tuple[str, ...] = (), **options):
    """Run (or resume) a sweep file, as ``harness sweep`` does; return its
    :class:`harness.engine.schedule.Outcome` (``.table`` is the results table).

    ``out`` defaults to ``results/<name>``, ``cache`` to ``results/.cache`` (or
    ``$HARNESS_CACHE``); ``set`` holds ``KEY.PATH=VALUE`` overrides; ``options`` are those of
    :class:`harness.engine.schedule.Options` (``jobs``, ``cell_timeout``, ``overwrite``, ...).
    """
    from harness.engine.schedule import Options
    from harness.engine.schedule import run_sweep as _run
    from harness.store.layout import DEFAULT_RESULTS, Layout, default_cache
    from harness.sweep.parser import load_sweep

    sweep = load_sweep(Path(sweep_file), list(set))
    layout = Layout(Path(out) if out else DEFAULT_RESULTS / sweep.name, Path(cache) if cache else default_cache())
    return _run(sweep, layout, Options(**{"progress": False, **options}))
