"""A sweep run as a race (``harness sweep FILE --search race``, issue 32): the grid's settings
(every combination of its swept values) raced over its seeds as trials
(:mod:`harness.analysis.race`), each round's cells run by the sweep engine into the same
results folder and table, so ``harness analyze`` reads a searched sweep as any other (the
settings the race dropped have fewer trials: the equivalence set leaves them out, as shown
worse or failed).

The race's state is the cells already recorded: a search stopped and started again replays
them (each saved cell is reused, not rerun) and goes on where it stopped; ``search.json``
beside the table records its rounds, what each dropped, and why it stopped.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict

from harness.analysis.load import ERROR
from harness.analysis.race import Race
from harness.errors import ConfigError, Status
from harness.store.layout import Layout, atomic_write_text, json_safe

SEARCH_FILE = "search.json"


def grid_settings(sweep) -> tuple[list[tuple], dict[tuple[int, int], int]]:
    """The grid's settings (its cells' swept values without the seed) in grid order, and each
    (trial, setting) -> the cell's index; trials are the sweep's seeds in order. Both searches
    (race and TPE) address the grid through it."""
    settings: list[tuple] = []
    index: dict[tuple[int, int], int] = {}
    trial = {s: t for t, s in enumerate(sweep.seeds)}
    for i, cell in enumerate(sweep.cells):
        values = tuple(cell.axis_values)
        if values not in settings:
            settings.append(values)
        index[trial[cell.config.seed], settings.index(values)] = i
    return settings, index


def cell_error(row: dict, metric: str) -> float:
    """A table row's ``metric`` as a search reads it: NaN for a failed cell or a missing or
    non-finite value (both searches count it as a failure, never as a number)."""
    if row.get("status") != Status.OK:
        return math.nan
    try:
        value = float(row.get(metric))
    except (TypeError, ValueError):
        return math.nan
    return value if math.isfinite(value) else math.nan


def run_search(sweep, layout: Layout, opts=None, first: int = 2, budget: int | None = None,
               metric: str = ERROR) -> Race:
    """Race the settings of ``sweep`` over its seeds, running each round's cells; returns the
    finished race (also written to ``search.json`` in the results folder)."""
    from harness.engine.schedule import run_sweep

    problems = ([f"--search-first {first}: expected an integer >= 2 (a race tests on paired seeds)"] if first < 2 else []) + \
        ([f"--search-budget {budget}: expected a number of cells >= 1"] if budget is not None and budget < 1 else [])
    if problems:
        raise ConfigError(problems)
    if len(sweep.seeds) < first:
        raise ConfigError([f"--search race: the sweep has {len(sweep.seeds)} seed(s); a race needs at least "
                           f"{first} (its first trials) and gains from many more (seeds: [0, 1, ..., 9])"])
    settings, index = grid_settings(sweep)
    if len(settings) < 2:
        raise ConfigError(["--search race: the sweep has one setting; there is nothing to race"])
    race = Race(len(settings), len(sweep.seeds), first=first, budget=budget)
    while not race.done:
        cells = race.ask()
        outcome = run_sweep(sweep, layout, opts, only={index[c] for c in cells})
        rows = {r["cell_id"]: r for r in outcome.table.to_dict("records")}
        race.tell({c: cell_error(rows.get(sweep.cells[index[c]].cell_id, {}), metric) for c in cells})
        _save(layout, sweep, race, settings, metric)
    return race


def _save(layout: Layout, sweep, race: Race, settings: list[tuple], metric: str) -> None:
    def name(s: int) -> str:
        return ", ".join(f"{k}={v}" for k, v in settings[s]) or "(one setting)"

    doc = {"search": "race", "test": "one-sided paired t against the best, Holm", "alpha": race.alpha,
           "first": race.first, "budget": race.budget, "metric": metric, "trials": list(sweep.seeds),
           "settings": [name(s) for s in range(len(settings))],
           "cells": race.cells, "grid_cells": len(sweep.cells), "stop_reason": race.stop_reason,
           "survivors": [name(s) for s in race.alive], "best": None if race.best is None else name(race.best),
           "rounds": [{**asdict(r), "trial_seed": sweep.seeds[r.trial]} for r in race.rounds]}
    atomic_write_text(layout.results / SEARCH_FILE, json.dumps(json_safe(doc), indent=1))
