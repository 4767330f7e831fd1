"""What the trials can conclude, on hand-worked numbers: Holm's correction, the paired tests,
the equivalence set, power and the trials needed, Page's trend test and the rule's regret."""

import math

import numpy as np
import pytest
from scipy.stats import t

from harness.analysis.conclude import conclude, conclusion_lines
from harness.analysis.resolve import (
    detectable_difference,
    equivalence_set,
    holm,
    page_trend,
    paired_power,
    paired_worse_p,
    regret,
    resolution,
    trials_needed,
)

NAN = math.nan
# Three trials (rows) of four settings (columns).
E = np.array([[1.0, 1.2, 2.0, 3.0],
              [1.1, 1.0, 2.2, 3.1],
              [0.9, 1.1, 2.1, 2.9]])


def test_holm_hand_worked():
    # Sorted 0.01, 0.03, 0.04: x3 = 0.03, x2 = 0.06, x1 = 0.04 raised to the running 0.06.
    assert holm([0.01, 0.04, 0.03, NAN])[:3] == pytest.approx([0.03, 0.06, 0.06])
    assert math.isnan(holm([0.01, 0.04, 0.03, NAN])[3])


def test_paired_worse_p_hand_worked():
    # Differences 1, 2, 3: mean 2, sd 1, t = 2 / (1 / sqrt 3) with 2 degrees of freedom.
    assert paired_worse_p([1, 2, 3]) == pytest.approx(t.sf(2 * math.sqrt(3), 2))
    assert paired_worse_p([2, 2]) == 0.0 and paired_worse_p([-1, -1]) == 1.0
    assert math.isnan(paired_worse_p([0, 0])) and math.isnan(paired_worse_p([1]))


def test_the_equivalence_set_hand_worked():
    # Best: column 0 (mean 1.0). Against it, column 1's differences are 0.2, -0.1, 0.2: mean 0.1,
    # sd 0.1732, t = 1, p = 0.2113; column 2's 1.0, 1.1, 1.2: p = 0.00137;
    # column 3: 2.0 every trial, p = 0. Holm: 0 x 3, 0.00137 x 2, 0.2113 x 1.
    eq = equivalence_set(E)
    assert eq.best == 0 and eq.members == (0, 1)
    assert eq.adjusted_p[1] == pytest.approx(t.sf(1.0, 2))
    assert eq.adjusted_p[2] == pytest.approx(2 * t.sf(1.1 / (0.1 / math.sqrt(3)), 2))
    assert eq.adjusted_p[3] == 0.0 and math.isnan(eq.adjusted_p[0])
    with_failure = E.copy()
    with_failure[1, 1] = NAN
    assert equivalence_set(with_failure).members == (0,)  # a setting a trial failed at is not compared


def test_power_and_the_trials_needed():
    # G*Power's value for a two-tailed paired t-test, effect dz = 1, n = 10, alpha 0.05: 0.8031.
    assert paired_power(1.0, 1.0, 10) == pytest.approx(0.8031, abs=5e-4)
    assert trials_needed(1.0, 1.0) == 10  # 9 trials give 0.76
    assert paired_power(1.0, 1.0, 9) < 0.8
    d = detectable_difference(1.0, 10)
    assert paired_power(d, 1.0, 10) == pytest.approx(0.8) and 0.99 < d < 1.0
    assert trials_needed(0.0, 1.0) is None and math.isnan(detectable_difference(1.0, 1))


def test_resolution_of_the_best_two():
    r = resolution(E, equivalence_set(E))
    assert r.runner_up == 1 and r.difference == pytest.approx(0.1) and r.sd == pytest.approx(math.sqrt(0.03))
    n = r.trials_needed
    assert paired_power(0.1, r.sd, n) >= 0.8 > paired_power(0.1, r.sd, n - 1)


def test_page_trend_hand_worked():
    # Every trial rises along the axis: ranks 1..4 in every row, L = 3 x (1 + 4 + 9 + 16) = 90; the
    # exact one-sided p is (1/24)^3 (only the identical ranking in every row reaches it), doubled.
    rising = np.array([[1.0, 2.0, 3.0, 4.0], [1.5, 2.5, 3.5, 4.5], [0.5, 0.6, 0.7, 0.8]])
    L, p = page_trend(rising)
    assert L == 90 and p == pytest.approx(2 / 24**3)
    assert page_trend(rising[:, ::-1]) == (90, pytest.approx(2 / 24**3))  # falling: the same evidence
    assert page_trend(rising[:1]) is None


def test_regret_hand_worked():
    # Picks 1, 1, 3: each trial's best is 1.0, 1.0, 0.9, so regrets 0.2, 0.0, 2.0 (mean 0.7333);
    # a random pick's: (0 + .2 + 1 + 2) / 4 = .8, (.1 + 0 + 1.2 + 2.1) / 4 = .85, (0 + .2 + 1.2 + 2) / 4 = .85.
    r = regret(E, [1, 1, 3], (0, 1))
    assert r.mean == pytest.approx(2.2 / 3) and r.random == pytest.approx(2.5 / 3)
    assert (r.in_equivalence, r.trials) == (2, 3) and r.low < r.mean < r.high
    assert regret(E, [None, None, None]) is None


def test_a_failed_pick_costs_the_trials_worst_and_a_cell_not_run_says_nothing():
    # E with a fifth setting that failed on trial 0, read 0.5 on trial 1 and was not run on trial 2.
    e = np.column_stack([E, [np.nan, 0.5, np.nan]])
    failed = np.zeros(e.shape, bool)
    failed[0, 4] = True
    # Picks 4, 4, 4: trial 0 failed, charged its worst that did not, 3.0 - 1.0 = 2.0; trial 1
    # picked its best, 0.5 (regret 0); trial 2 never ran it: left out. Random: trial 0 over its
    # four, (0 + .2 + 1 + 2) / 4 = .8; trial 1 over five with best 0.5, (.6 + .5 + 1.7 + 2.6 + 0) / 5 = 1.08.
    r = regret(e, [4, 4, 4], (4,), failed)
    assert (r.mean, r.trials, r.failed, r.in_equivalence) == (pytest.approx(1.0), 2, 1, 2)
    assert r.random == pytest.approx((0.8 + 1.08) / 2)
    # Without the mask every NaN is a cell not run: the failed trial would go unpunished.
    assert regret(e, [4, 4, 4], (4,)).trials == 1


def test_the_conclusion_charges_a_pick_of_a_setting_left_out_of_the_tests():
    # Settings 0, 1, 2, 4 measured on every trial (E), a fifth, 8, failed on trial 0 and was 0.5
    # on the others; the rule picks 8 on every trial: regrets 3.0 - 1.0 = 2.0 (failed), then 0
    # (8 is trial 1's and trial 2's best: 0.5), mean 2/3, and 8 is not in the equivalence set.
    e = np.column_stack([E, [np.nan, 0.5, 0.5]])
    failed = np.zeros(e.shape, bool)
    failed[0, 4] = True
    c = conclude([0, 1, 2, 4], E, True, {0: 8, 1: 8, 2: 8}, ([0, 1, 2, 4, 8], e, failed))
    r = c["rule_regret"]
    assert (r["trials"], r["failed"], r["in_equivalence"]) == (3, 1, 0) and r["mean"] == pytest.approx(2 / 3)
    assert "its pick failed on 1, charged that trial's worst" in "\n".join(conclusion_lines(c, str))
    assert conclude([0, 1, 2, 4], E, True, {0: 8, 1: 8, 2: 8})["rule_regret"] is None  # the old reading: no trial


def test_the_conclusion_and_its_lines():
    c = conclude([0, 1, 2, 4], E, True, {0: 1, 1: 1, 2: 4})
    assert c["best"] == 0 and c["equivalent"] == [0, 1] and c["runner_up"] == 1 and c["trend"]["p"] < 0.05
    assert c["rule_regret"]["in_equivalence"] == 2
    text = "\n".join(conclusion_lines(c, str))
    assert "not shown worse than it: 0, 1 (2 settings)" in text and "Page's L" in text and "needs about" in text
    assert conclude([0], E[:, :1], True, {}) is None and conclude([0, 1], E[:1, :2], True, {}) is None
