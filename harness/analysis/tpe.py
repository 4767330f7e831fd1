"""A sweep's settings searched by Optuna's TPE sampler (``harness sweep FILE --search tpe``,
issue 32).

Each trial of the study is one setting of the grid (a value of every swept axis), measured on
every seed of the sweep: its objective is the mean error over those cells, and a setting whose
cell failed on any seed counts as the worst error met so far (a researcher who chose it lost a
reconstruction; the race drops it likewise). Where the grid is the product of its axes, each
axis is one dimension of the search: an axis of numbers as the index of its value, so the
sampler's Parzen estimators see the axis's order (angle, factor, kernel, clip limit); any
other (text, a list of scenes) as a category. Zipped axes make one categorical dimension of the
grid's settings.

The search is deterministic and needs no state of its own: the sampler is made afresh for each
trial, seeded by the search's seed and the trial's number, so trial k's suggestion depends only
on the trials before it, and their values come from the cells recorded in the table. A search
stopped and started again replays its earlier trials from the table (no cell runs twice) and
suggests what an uninterrupted one would. A suggestion already measured costs nothing and is
told again (the sampler learns it is still the value it was). ``search.json`` beside the table
records every trial, the pick and why the search stopped. With the same Optuna version the same
seed gives the same trials.

:func:`tpe_search` is pure given its ``measure`` callback: the sweep drives it with the engine
(:func:`run_tpe`), the replay of the committed full grids with table look-ups
(:mod:`harness.analysis.replay`, ``harness evaluate tpe``).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from harness.errors import ConfigError
from harness.store.layout import Layout, atomic_write_text, json_safe

#: Seeds are drawn as (search seed x this + trial number): distinct for any trial count used.
SEED_STRIDE = 1_000_003
#: The objective of a setting that failed before any setting succeeded (percent error).
FAILED_BEFORE_ANY = 100.0


@dataclass(frozen=True)
class Dimension:
    """One dimension of the search: ``n`` values, ordered (an integer index) or categorical."""

    name: str
    n: int
    ordered: bool


@dataclass(frozen=True)
class Space:
    """The grid's settings as a search space: its dimensions and each point's setting index."""

    dims: tuple[Dimension, ...]
    index: dict  # tuple of per-dimension indices -> setting index

    def distributions(self) -> dict:
        from optuna.distributions import CategoricalDistribution, IntDistribution

        return {d.name: IntDistribution(0, d.n - 1) if d.ordered else CategoricalDistribution(list(range(d.n)))
                for d in self.dims}

    def setting(self, params: dict) -> int:
        return self.index[tuple(int(params[d.name]) for d in self.dims)]


def _number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def space_of(settings: list[tuple]) -> Space:
    """The search space of ``settings`` (each a tuple of ``(axis path, value)``, all over the same
    axes): one dimension per axis where the settings are every combination of the axes' values
    (a swept axis of one value is no dimension), else one categorical dimension of settings."""
    if not settings:
        raise ValueError("a search needs at least one setting")
    paths = [p for p, _ in settings[0]]
    values = [list(dict.fromkeys(_key(s[i][1]) for s in settings)) for i in range(len(paths))]
    if math.prod(len(v) for v in values) == len(settings) and paths:
        raw = [[next(s[i][1] for s in settings if _key(s[i][1]) == k) for k in values[i]] for i in range(len(paths))]
        dims = tuple(Dimension(paths[i], len(values[i]), all(_number(v) for v in raw[i]))
                     for i in range(len(paths)) if len(values[i]) > 1)
        kept = [i for i in range(len(paths)) if len(values[i]) > 1]
        index = {tuple(values[i].index(_key(s[i][1])) for i in kept): j for j, s in enumerate(settings)}
        if len(index) == len(settings):
            return Space(dims, index)
    return Space((Dimension("setting", len(settings), False),), {(j,): j for j in range(len(settings))})


def _key(v):
    """A hashable form of an axis value (a list of scenes' value is a dict)."""
    return json.dumps(v, sort_keys=True, default=str) if isinstance(v, (dict, list)) else v


@dataclass
class Trial:
    number: int
    setting: int
    value: float  # the objective told (a failed setting: the worst met so far)
    error: float  # the setting's mean error, NaN where a cell failed
    new: bool  # whether this trial measured the setting (False: told again from the table)


@dataclass
class TpeResult:
    n_settings: int
    budget: int  # settings the search may measure
    seed: int
    trials: list[Trial] = field(default_factory=list)
    stop_reason: str = ""

    @property
    def measured(self) -> dict[int, float]:
        """Each setting measured -> its mean error (NaN: a cell failed), in the order first measured."""
        return {t.setting: t.error for t in self.trials if t.new}

    @property
    def best(self) -> int | None:
        """The measured setting with the lowest mean error (ties: the first measured)."""
        ok = [(e, k, s) for k, (s, e) in enumerate(self.measured.items()) if math.isfinite(e)]
        return min(ok)[2] if ok else None


@contextlib.contextmanager
def _quiet_optuna():
    """Optuna's per-trial INFO lines off while a search runs, then as they were."""
    import optuna

    level = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        yield optuna
    finally:
        optuna.logging.set_verbosity(level)


def tpe_search(space: Space, measure: Callable[[int], float], budget: int, seed: int = 0,
               n_startup: int | None = None, max_trials: int | None = None,
               on_trial: Callable[[TpeResult], None] | None = None) -> TpeResult:
    """Search ``space`` with TPE until ``budget`` settings are measured (or every setting, or
    ``max_trials`` trials, default 10 x the settings): ``measure(setting) -> mean error`` (NaN:
    failed) is called once per setting, ``on_trial(result so far)`` after every trial.
    ``n_startup`` random trials first (default a third of the settings, 2 to 10)."""
    n = len(space.index)
    if budget < 1:
        raise ValueError("a search's budget is at least one setting")
    budget = min(budget, n)
    n_startup = max(2, min(10, n // 3)) if n_startup is None else n_startup
    max_trials = 10 * n if max_trials is None else max_trials
    result = TpeResult(n, budget, seed)
    errors: dict[int, float] = {}
    with _quiet_optuna() as optuna:
        study = optuna.create_study(direction="minimize")
        distributions = space.distributions()
        while True:
            if len(errors) >= budget:
                result.stop_reason = "every setting measured" if budget == n else "budget spent"
                break
            if len(result.trials) >= max_trials:
                result.stop_reason = "trials spent (the sampler kept suggesting measured settings)"
                break
            number = len(result.trials)
            study.sampler = optuna.samplers.TPESampler(seed=seed * SEED_STRIDE + number, n_startup_trials=n_startup)
            trial = study.ask(distributions)
            s = space.setting(trial.params) if space.dims else 0
            new = s not in errors
            if new:
                errors[s] = float(measure(s))
            finite = [e for e in errors.values() if math.isfinite(e)]
            value = errors[s] if math.isfinite(errors[s]) else (max(finite) if finite else FAILED_BEFORE_ANY)
            study.tell(trial, value)
            result.trials.append(Trial(number, s, value, errors[s], new))
            if on_trial is not None:
                on_trial(result)
    if on_trial is not None:
        on_trial(result)
    return result


def random_search(n_settings: int, budget: int, rng: np.random.Generator) -> list[int]:
    """The baseline: ``budget`` settings drawn at random without replacement."""
    return [int(s) for s in rng.permutation(n_settings)[:min(budget, n_settings)]]


# --------------------------------------------------------------------------------------------
# The sweep driven by the search


def run_tpe(sweep, layout: Layout, opts=None, budget: int | None = None, seed: int = 0, metric: str | None = None) -> TpeResult:
    """Search the settings of ``sweep`` with TPE, each suggested setting run on every seed by the
    engine into the results folder; ``budget`` in cells (default half the grid's, rounded up to
    whole settings). Writes ``search.json`` after every trial."""
    from harness.analysis.load import ERROR
    from harness.analysis.search import cell_error, grid_settings
    from harness.engine.schedule import run_sweep

    try:
        import optuna
    except ImportError:
        raise ConfigError(["--search tpe needs Optuna: pip install 'photogrammetry-harness[search]'"]) from None
    metric = metric or ERROR
    settings, index = grid_settings(sweep)
    n_seeds = len(sweep.seeds)
    if len(settings) < 2:
        raise ConfigError(["--search tpe: the sweep has one setting; there is nothing to search"])
    if seed < 0:
        raise ConfigError([f"--search-seed {seed}: expected an integer >= 0"])
    if budget is not None and budget < n_seeds:
        raise ConfigError([f"--search-budget {budget}: a TPE trial runs a setting on all {n_seeds} seeds; "
                           f"give at least {n_seeds} cells"])
    per_setting = math.ceil(len(settings) / 2) if budget is None else budget // n_seeds

    def measure(s: int) -> float:
        cells = sorted(index[t, s] for t in range(n_seeds))
        outcome = run_sweep(sweep, layout, opts, only=set(cells))
        rows = {r["cell_id"]: r for r in outcome.table.to_dict("records")}
        errors = [cell_error(rows.get(sweep.cells[i].cell_id, {}), metric) for i in cells]
        return float(np.mean(errors)) if all(math.isfinite(e) for e in errors) else math.nan

    space = space_of(settings)
    for line in resume_warnings(layout, seed, optuna.__version__):
        print(f"harness: warning: {line}", file=sys.stderr)
    return tpe_search(space, measure, per_setting, seed,
                      on_trial=lambda r: _save(layout, sweep, settings, space, r, metric, n_seeds))


def resume_warnings(layout: Layout, seed: int, optuna_version: str) -> list[str]:
    """Why a TPE search started again in a results folder may not suggest what its first run did:
    its ``search.json`` (read as bounded data; nothing in it is used but these two fields) was
    written with another Optuna version, or with another ``--search-seed``. The cells already in
    the table are reused either way."""
    from harness.analysis.search import SEARCH_FILE
    from harness.userfiles import read_bounded

    path = layout.results / SEARCH_FILE
    if not path.is_file():
        return []
    try:
        doc = json.loads(read_bounded(path, 16 * 2**20, "a search's record"))
    except (ConfigError, ValueError, RecursionError):
        return []
    if not isinstance(doc, dict) or doc.get("search") != "tpe":
        return []
    out = []
    before = doc.get("optuna")
    if isinstance(before, str) and before != optuna_version:
        out.append(f"{path}: the search was begun with Optuna {before[:40]} and goes on with {optuna_version}; "
                   "the sampler may suggest other settings than an uninterrupted run would have (the cells "
                   "already measured are reused)")
    if isinstance(doc.get("seed"), int) and doc["seed"] != seed:
        out.append(f"{path}: the search was begun with --search-seed {doc['seed']} and goes on with {seed}: "
                   "a different search (the cells already measured are reused)")
    return out


def _save(layout: Layout, sweep, settings, space: Space, result: TpeResult, metric: str, n_seeds: int) -> None:
    import optuna

    from harness.analysis.search import SEARCH_FILE

    def name(s: int) -> str:
        return ", ".join(f"{k}={v}" for k, v in settings[s]) or "(one setting)"

    trials, best = result.trials, result.best
    doc = {"search": "tpe", "sampler": f"optuna TPESampler, reseeded each trial with seed x {SEED_STRIDE} + trial",
           "optuna": optuna.__version__, "seed": result.seed, "metric": metric,
           "dimensions": [{"axis": d.name, "values": d.n, "as": "ordered index" if d.ordered else "category"}
                          for d in space.dims],
           "trials_per_setting": n_seeds, "seeds": list(sweep.seeds),
           "budget_settings": result.budget, "grid_settings": len(settings),
           "grid_cells": len(sweep.cells),
           "cells": n_seeds * sum(1 for t in trials if t.new), "settings": [name(s) for s in range(len(settings))],
           "trials": [{"number": t.number, "setting": name(t.setting), "mean_error": t.error, "told": t.value,
                       "measured_now": t.new} for t in trials],
           "best": None if best is None else name(best), "stop_reason": result.stop_reason}
    atomic_write_text(layout.results / SEARCH_FILE, json.dumps(json_safe(doc), indent=1))
