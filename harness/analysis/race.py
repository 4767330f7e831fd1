"""Search instead of a full grid: a race over the settings of one axis (issue 32).

A full grid measures every setting on every trial. A race measures every setting on the first
``first`` trials, then, after each trial, drops the settings shown worse than the best so far
and measures only the survivors on the next trial, until one survives (the best is resolved),
the trials run out, or a budget of cells is spent. It is Birattari's racing with the paired
t-test against the best, Holm-corrected (the "t-race" of irace), the same test
:func:`harness.analysis.resolve.equivalence_set` draws the full grid's equivalence set with, so
the race's survivors are that set computed on the trials it ran; a setting that fails on a trial
is dropped (the full grid's set leaves it out too).

The race is pure: :class:`Race` says which cells it wants next (:meth:`Race.ask`), is told
their errors (:meth:`Race.tell`) and decides. :func:`replay` drives it from a table already
measured, so a search is validated offline on the committed full grids (each cell's number
taken from the table when the race asks for it); the same object can drive a live sweep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from harness.analysis.resolve import ALPHA, equivalence_set


@dataclass
class Round:
    """One trial of the race: the settings it measured and those dropped after it."""

    trial: int
    measured: tuple[int, ...]
    dropped: tuple[int, ...] = ()
    failed: tuple[int, ...] = ()


@dataclass
class Race:
    """A race over ``n_settings`` settings and at most ``n_trials`` trials."""

    n_settings: int
    n_trials: int
    first: int = 2
    alpha: float = ALPHA
    budget: int | None = None  # most cells to measure (None: no limit but the trials)
    errors: dict[tuple[int, int], float] = field(default_factory=dict)  # (trial, setting) -> error
    alive: list[int] = field(default_factory=list)
    rounds: list[Round] = field(default_factory=list)
    trial: int = 0  # trials completed
    stop_reason: str = ""

    def __post_init__(self):
        if self.n_settings < 1 or self.n_trials < 1:
            raise ValueError("a race needs at least one setting and one trial")
        if self.first < 2:
            raise ValueError("a race tests on paired trials: first must be at least 2")
        self.alive = list(range(self.n_settings))

    @property
    def cells(self) -> int:
        return len(self.errors)

    @property
    def done(self) -> bool:
        return bool(self.stop_reason)

    def ask(self) -> list[tuple[int, int]]:
        """The cells (trial, setting) the race wants measured next: the survivors on the next
        trial; empty once it has stopped."""
        if self.done:
            return []
        return [(self.trial, s) for s in self.alive]

    def tell(self, results: dict[tuple[int, int], float]) -> None:
        """The errors of the cells :meth:`ask` gave (NaN: the cell failed); then decides."""
        wanted = self.ask()
        missing = [c for c in wanted if c not in results]
        if missing:
            raise ValueError(f"the race asked for {len(wanted)} cells and was told {len(wanted) - len(missing)}")
        for c in wanted:
            self.errors[c] = float(results[c])
        self.rounds.append(Round(self.trial, tuple(self.alive)))
        self.trial += 1
        if self.trial >= self.first:
            self._eliminate()
        if len(self.alive) <= 1:
            self.stop_reason = "resolved" if self.alive else "every setting failed"
        elif self.trial >= self.n_trials:
            self.stop_reason = "trials spent"
        elif self.budget is not None and self.cells + len(self.alive) > self.budget:
            self.stop_reason = "budget spent"

    def matrix(self, settings: list[int] | None = None) -> np.ndarray:
        """trials run x ``settings`` (default: the survivors) errors (NaN: failed or not run)."""
        settings = self.alive if settings is None else settings
        return np.array([[self.errors.get((t, s), math.nan) for s in settings] for t in range(self.trial)])

    def _eliminate(self) -> None:
        m = self.matrix()
        failed = tuple(s for j, s in enumerate(self.alive) if not np.isfinite(m[:, j]).all())
        eq = equivalence_set(m, self.alpha)
        keep = [self.alive[j] for j in eq.members] if eq is not None else []
        dropped = tuple(s for s in self.alive if s not in keep and s not in failed)
        self.rounds[-1].dropped, self.rounds[-1].failed = dropped, failed
        self.alive = keep

    @property
    def best(self) -> int | None:
        """The survivor with the lowest mean error over the trials run (None if none survived)."""
        if not self.alive:
            return None
        m = self.matrix()
        return min(self.alive, key=lambda s: (float(m[:, self.alive.index(s)].mean()), s))


def run_race(race: Race, measure) -> Race:
    """Run ``race`` to its end, ``measure(cells) -> {cell: error}`` measuring each batch."""
    while not race.done:
        race.tell(measure(race.ask()))
    return race


@dataclass(frozen=True)
class Replay:
    """A race replayed on a full trials x settings table, against the full grid's answer."""

    cells: int  # the race measured
    total: int  # the full grid measured
    pick: int | None
    survivors: tuple[int, ...]
    grid_best: int | None
    grid_equivalent: tuple[int, ...]
    stop_reason: str
    rounds: tuple[Round, ...]

    @property
    def fraction(self) -> float:
        return self.cells / self.total if self.total else math.nan

    @property
    def pick_in_grid_set(self) -> bool:
        return self.pick is not None and self.pick in self.grid_equivalent


def replay(errors: np.ndarray, first: int = 2, alpha: float = ALPHA, budget: int | None = None) -> Replay:
    """Race over the columns of a full ``errors`` table (trials x settings, NaN where a cell
    failed), each cell's error read from the table when the race asks for it; and the full
    grid's answer (its equivalence set over the settings that never failed)."""
    e = np.asarray(errors, float)
    n_trials, n_settings = e.shape
    race = run_race(Race(n_settings, n_trials, first, alpha, budget), lambda cells: {c: e[c] for c in cells})
    usable = [j for j in range(n_settings) if np.isfinite(e[:, j]).all()]
    eq = equivalence_set(e[:, usable], alpha) if usable else None
    grid_set = tuple(usable[j] for j in eq.members) if eq is not None else ()
    return Replay(race.cells, int(e.size), race.best, tuple(race.alive),
                  usable[eq.best] if eq is not None else None, grid_set, race.stop_reason, tuple(race.rounds))
