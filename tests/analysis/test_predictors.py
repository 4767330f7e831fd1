"""Early predictors judged out of sample (harness.analysis.predictors): hand-worked regrets and a
hand-worked leave-one-out."""

import math

import numpy as np
import pytest

from harness.analysis.predictors import (
    COUNT_RULES,
    GEOMETRY_RULES,
    RULES,
    Case,
    evaluate,
    has_geometry,
    leave_one_out,
    score,
)


def _stats(pct_inliers, inliers, features=(1000, 1000, 1000), putative=(600, 600, 600), pct_matched=(30, 30, 30)):
    return {"first3_pct_inliers": np.array(pct_inliers, float), "first3_inliers": np.array(inliers, float),
            "first3_features": np.array(features, float), "first3_putative": np.array(putative, float),
            "first3_pct_matched": np.array(pct_matched, float)}


# % inliers peaks only at setting 1 (the paper's rule picks it); the most inliers is setting 0.
STATS = _stats([90, 95, 80], [500, 400, 100])


def _case(errors, equivalent=(0, 1), sweep="a", subject="cuboid"):
    return Case(sweep, subject, "x", STATS, np.array(errors, float), tuple(equivalent))


def test_the_rules_pick_what_they_say():
    assert RULES["paper"][1](STATS) == 1
    assert RULES["max-pct-inliers"][1](STATS) == 1
    assert RULES["max-inliers"][1](STATS) == 0
    # inliers per feature: 0.5, 0.4, 0.1 -> 0; inliers x % inliers: 45000, 38000, 8000 -> 0
    assert RULES["max-inlier-share"][1](STATS) == 0 and RULES["max-inliers-x-pct"][1](STATS) == 0
    flat = _stats([90, 90, 90], [5, 5, 5])
    assert RULES["max-inliers"][1](flat) is None and RULES["paper"][1](flat) is None  # nothing to point at


def test_the_geometry_rules_pick_what_they_say_and_nothing_without_it():
    geo = dict(STATS, first3_coverage_pct=np.array([20.0, 60.0, 90.0]),  # inliers x coverage: 10000, 24000, 9000
               first3_mini_registered=np.array([3, 3, 2]), first3_mini_points=np.array([300, 200, 900]),
               first3_mini_reproj_px=np.array([0.6, 0.4, 0.1]), first3_mini_track_length=np.array([2.9, 3.0, 2.0]),
               first3_tri_angle_deg=np.array([16.0, 15.0, 30.0]), image_width=np.array([2048.0, 2048.0, 2048.0]))
    assert RULES["max-coverage"][1](geo) == 2 and RULES["max-inliers-x-coverage"][1](geo) == 1
    # setting 2 mapped only two of its three images: the mini-reconstruction rules pass it over
    assert RULES["max-mini-points"][1](geo) == 0 and RULES["min-mini-reproj"][1](geo) == 1
    # the error as an angle: 0.6 px of a 2048-px image is 0.29 per mille, 0.4 px of 1024 is 0.39
    resized = dict(geo, image_width=np.array([2048.0, 1024.0, 2048.0]))
    assert RULES["min-mini-reproj"][1](resized) == 0
    assert RULES["max-mini-track"][1](geo) == 1 and RULES["max-tri-angle"][1](geo) == 0
    for name in ("max-coverage", "max-inliers-x-coverage", "max-tri-angle", "min-mini-reproj", "max-mini-points",
                 "max-mini-track"):
        assert RULES[name][1](STATS) is None, name  # a table without the geometry: no pick


def test_the_rules_split_by_what_a_table_must_hold():
    assert set(COUNT_RULES) | set(GEOMETRY_RULES) == set(RULES) and not set(COUNT_RULES) & set(GEOMETRY_RULES)
    assert "paper" in COUNT_RULES
    assert not has_geometry(_case([1.0, 2.0, 4.0]))
    geo = dict(STATS, first3_mini_registered=np.array([3, math.nan, 0]))
    assert has_geometry(Case("a", "cuboid", "x", geo, np.array([1.0, 2.0, 4.0]), (0,)))


def test_regret_is_the_picks_error_over_the_trials_best_against_a_random_pick():
    case = _case([1.0, 2.0, 4.0])
    # a random pick expects (0 + 1 + 3) / 3 = 4/3 over the best
    assert score(case, 0) == (0.0, 0.0, True)
    assert score(case, 1) == pytest.approx((1.0, 0.75, True))
    assert score(case, 2) == pytest.approx((3.0, 2.25, False))
    assert score(case, None) is None


def test_a_pick_that_failed_costs_the_worst_setting_that_did_not():
    case = _case([1.0, math.nan, 3.0], equivalent=(0,))
    # random among the two that did not fail: (0 + 2) / 2 = 1
    assert score(case, 1) == pytest.approx((2.0, 2.0, False))
    assert score(_case([1.0, 1.0, math.nan]), 0) is None  # a tie: nothing to lose
    assert score(_case([1.0, math.nan, math.nan]), 0) is None


def test_evaluate_averages_over_the_cases_with_an_interval():
    cases = [_case([1.0, 2.0, 4.0]), _case([2.0, 1.0, 4.0], equivalent=(1,))]
    s = evaluate("paper", cases)  # picks 1 in both: regret 1 (0.75 of random), then 0 (it is the best)
    assert s.cases == 2 and s.regret == pytest.approx(0.5)
    assert s.normalised == pytest.approx(0.375)
    # t(0.975, 1) = 12.706, sd of (0.75, 0) = 0.5303: half-width 12.706 x 0.5303 / sqrt 2 = 4.765
    assert s.low == pytest.approx(0.375 - 4.765, abs=1e-3) and s.high == pytest.approx(0.375 + 4.765, abs=1e-3)
    assert s.in_equivalence == 2


def test_leave_one_sweep_out_chooses_on_the_others_and_scores_on_the_one_held_out():
    """Sweeps a and b: setting 0 (the most inliers) is best in every trial, so max-inliers beats
    the paper's rule (setting 1) on each training fold and is chosen for the other; held out,
    it costs 0 where the paper's costs 0.75 of a random pick in every trial."""
    cases = [_case([1.0, 2.0, 4.0], (0,), sweep=s) for s in ("a", "a", "b", "b")]
    cases[1] = _case([1.0, 2.0, 4.5], (0,), sweep="a")
    out = leave_one_out(cases, "sweep", rules=["paper", "max-inliers"])
    assert [f.fold for f in out.folds] == ["a", "b"]
    assert all(f.chosen == "max-inliers" for f in out.folds)
    assert out.folds[0].chosen_score.normalised == 0.0
    # the paper's rule in a: regret 1 against random 4/3 (0.75) and 1 against 4.5/3 (2/3)
    assert out.folds[0].paper_score.normalised == pytest.approx((0.75 + 2 / 3) / 2)
    assert out.cases == 4
    assert out.difference == pytest.approx(-(0.75 + 2 / 3 + 0.75 + 0.75) / 4)
    assert out.beats_paper  # every difference negative, the interval below zero


def test_a_rule_no_better_on_the_others_is_not_said_to_beat_the_paper():
    # In a the most inliers is right, in b the paper's rule: each fold chooses the rule the
    # other fold liked, which loses where it is held out.
    cases = [_case([1.0, 2.0, 4.0], (0,), sweep="a"), _case([2.0, 1.0, 4.0], (1,), sweep="b")]
    out = leave_one_out(cases, "sweep", rules=["paper", "max-inliers"])
    # a held out: trained on b, where the paper's rule costs 0 and max-inliers 0.75 -> paper,
    # which ties with itself on a (difference 0); b held out: trained on a -> max-inliers,
    # which costs 0.75 on b where the paper's costs 0.
    assert [f.chosen for f in out.folds] == ["paper", "max-inliers"]
    assert out.difference == pytest.approx(0.375) and not out.beats_paper
