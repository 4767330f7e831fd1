"""The race (harness.analysis.race, issue 32): on synthetic tables with a known best, it drops
what is clearly worse early, keeps what it cannot tell apart, and its survivors are the full
grid's equivalence set on the trials it ran."""

import math

import numpy as np
import pytest

from harness.analysis.race import Race, replay, run_race
from harness.analysis.resolve import equivalence_set


def _table(means, sd, trials, seed=0):
    rng = np.random.default_rng(seed)
    block = rng.normal(0.0, 1.0, (trials, 1))  # a trial's shared effect: the trials are blocks
    return np.asarray(means, float)[None, :] + block + rng.normal(0.0, sd, (trials, len(means)))


def test_a_hand_worked_race_drops_the_clearly_worse_after_the_first_two_trials():
    # Setting 0 is best by 1 on every trial, with a little scatter; 1 and 2 are worse by 5
    # and 0.01: after 2 trials the paired t of setting 1 against 0 is (5.0 +- 0.1): p << 0.05.
    e = np.array([[1.00, 6.00, 1.01],
                  [2.00, 7.10, 2.02],
                  [1.50, 6.40, 1.49],
                  [1.20, 6.30, 1.22]])
    race = Race(3, 4)
    assert race.ask() == [(0, 0), (0, 1), (0, 2)]
    race.tell({c: e[c] for c in race.ask()})
    assert race.alive == [0, 1, 2] and not race.rounds[0].dropped  # one trial: nothing tested
    race.tell({c: e[c] for c in race.ask()})
    # diffs of 1 against 0: 5.0, 5.1 -> t = 5.05 / (0.0707 / sqrt 2) = 101, one-sided p = 0.0031;
    # of 2: 0.01, 0.02 -> t = 3, p = 0.102; Holm: 2 x 0.0031 = 0.0063 < 0.05, 0.102 stays.
    assert race.rounds[1].dropped == (1,)
    assert race.alive == [0, 2]
    assert race.ask() == [(2, 0), (2, 2)]
    run_race(race, lambda cells: {c: e[c] for c in cells})
    assert race.cells == 3 + 3 + 2 + 2 and race.stop_reason == "trials spent"
    assert race.best == 0


def test_a_failed_cell_drops_its_setting_and_the_race_can_resolve():
    e = np.array([[1.0, math.nan, 3.0], [1.1, 2.0, 3.2], [0.9, 2.1, 2.9]])
    r = replay(e)
    assert r.rounds[1].failed == (1,)
    # 2 against 0: diffs 2.0, 2.1 -> t = 41, p = 0.0077 < 0.05: dropped; 0 alone is resolved.
    assert r.survivors == (0,) and r.pick == 0 and r.stop_reason == "resolved"
    assert r.cells == 6 and r.total == 9 and r.fraction == pytest.approx(2 / 3)
    assert r.grid_best == 0 and r.pick_in_grid_set


def test_the_race_finds_a_known_best_in_a_fraction_of_the_grid():
    """Ten settings, one best by 1.0 and a scatter of 0.3 between settings within a trial: over
    20 trials the race resolves the best with far fewer cells than the 200 of the grid, on
    every one of 20 random tables."""
    means = [0.0] + [1.0 + 0.2 * k for k in range(9)]
    for seed in range(20):
        r = replay(_table(means, 0.3, 20, seed))
        assert r.pick == 0, seed
        assert r.stop_reason == "resolved"
        assert r.fraction < 0.35, (seed, r.fraction)
        assert r.pick_in_grid_set


def test_settings_it_cannot_tell_apart_survive_as_in_the_full_grid():
    """Two settings equal in truth and the rest far worse: both survive to the end (the race
    never resolves a tie), and its survivors are the full grid's equivalence set."""
    e = _table([0.0, 0.0, 3.0, 3.0, 4.0], 0.3, 12, seed=3)
    r = replay(e)
    assert set(r.survivors) == {0, 1}
    assert r.stop_reason == "trials spent"
    assert set(r.survivors) == set(equivalence_set(e).members) == set(r.grid_equivalent)
    assert r.cells == 5 * 2 + 2 * 10  # the three worse ones dropped after the first two trials


def test_the_budget_stops_the_race_before_it_would_overspend():
    e = _table([0.0, 0.1, 0.2, 0.3], 0.5, 10, seed=1)
    r = replay(e, budget=13)
    assert r.cells <= 13 and r.stop_reason in ("budget spent", "resolved")


def test_the_race_refuses_what_it_cannot_test():
    with pytest.raises(ValueError, match="first must be at least 2"):
        Race(3, 5, first=1)
    with pytest.raises(ValueError, match="at least one setting"):
        Race(0, 5)
    race = Race(2, 3)
    with pytest.raises(ValueError, match="asked for 2 cells"):
        race.tell({(0, 0): 1.0})
