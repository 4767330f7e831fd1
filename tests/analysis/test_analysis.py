"""The analysis rules on hand-worked numbers, and report/figures from a synthetic results folder."""

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.analysis.findings import SeedVerdict, pooled_agreement
from harness.analysis.load import AxisInfo, load_results, summarise
from harness.analysis.report import analyze
from harness.analysis.rules import compromise, highest_inliers, local_peaks, lowest_error
from harness.analysis.significance import friedman_permutation, spearman, wilson_interval
from harness.cli import main

NAN = math.nan
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("values, peaks", [
    ([1, 3, 2, 5, 4], [1, 3]),
    ([5, 1, 2], [0, 2]),  # end points count
    ([1, 3, 3, 2], [1]),  # a plateau counts once, at its first index
    ([1, NAN, 3, 2], [2]),  # NaN is skipped over, not a trough
    ([2, 2, 2], [0]),
    ([7], [0]),
    ([NAN, NAN], []),
    ([], []),
])
def test_local_peaks(values, peaks):
    assert local_peaks(values) == peaks


def test_compromise_picks_the_balanced_peak_not_the_highest():
    # Peaks of % inliers at 1 (95) and 3 (96). Scaled to [0, 1]: matched m = [1, .75, .5, .25, 0]
    # (median .5); features f = [0, .5, .55, .75, 1] (median .55). Imbalance at 1: .25 + .05 = .30;
    # at 3: .25 + .20 = .45; so the rule picks 1 although 3 has more inliers.
    c = compromise([90, 95, 92, 96, 91], [40, 35, 30, 25, 20], [1000, 2000, 2100, 2500, 3000])
    assert c.peaks == (1, 3)
    assert c.index == 1
    assert c.imbalance[1] == pytest.approx(0.30) and c.imbalance[3] == pytest.approx(0.45)
    assert highest_inliers([90, 95, 92, 96, 91]) == 3


def test_compromise_tie_goes_to_more_inliers():
    # Symmetric statistics: both peaks are .25 + .25 = .5 from the medians; 96 beats 95.
    c = compromise([90, 95, 92, 96, 91], [40, 35, 30, 25, 20], [1000, 1500, 2000, 2500, 3000])
    assert c.imbalance[1] == pytest.approx(0.5) == c.imbalance[3]
    assert c.index == 3


def test_compromise_with_nothing_matched():
    c = compromise([NAN, NAN], [0, 0], [10, 20])
    assert c.index is None and c.peaks == ()
    assert highest_inliers([NAN, NAN]) is None


def test_compromise_makes_no_pick_on_a_flat_line():
    # A camera-model axis: the first three images are matched before the model matters, so
    # every setting has the same statistics; the rule has nothing to point at.
    c = compromise([93.0, 93.0, NAN], [25.0, 25.0, 25.0], [1915, 1915, 1915])
    assert c.index is None and c.peaks == ()
    # One finite value is still that one peak, and a plateau that is not the whole line counts.
    assert compromise([NAN, 93.0], [1, 2], [1, 2]).index == 1
    assert compromise([93.0, 93.0, 92.0], [1, 2, 3], [1, 2, 3]).peaks == (0,)


def test_lowest_error_avoids_settings_that_failed_on_some_seeds():
    assert lowest_error([0.3, 0.1, 0.2]) == 1
    assert lowest_error([0.3, 0.1, 0.2], n_failed=[0, 1, 0]) == 2
    assert lowest_error([0.3, 0.1, 0.2], n_failed=[1, 1, 1]) == 1  # all had failures
    assert lowest_error([NAN, NAN]) is None


def test_spearman_hand_worked_with_a_tie():
    # y ranks [1, 2, 3.5, 5, 3.5]; Pearson of ranks = 8 / sqrt(10 * 9.5).
    rho, p, n = spearman([1, 2, 3, 4, 5], [5, 6, 7, 8, 7])
    assert rho == pytest.approx(8 / math.sqrt(95))
    assert n == 5 and 0 < p < 1
    assert spearman([1, 2, 3], [3, 2, 1])[0] == pytest.approx(-1.0)
    rho, p, n = spearman([1, 2, NAN, 4], [1, 2, 3, NAN])  # two finite pairs
    assert math.isnan(rho) and math.isnan(p) and n == 2
    assert math.isnan(spearman([1, 1, 1], [1, 2, 3])[0])  # constant


def test_summarise_averages_errors_over_ok_cells_and_counts_failures():
    t = pd.DataFrame({
        "v": [1.0, 1.0, 2.0, 2.0],
        "status": ["ok", "ok", "ok", "failed"],
        "failure_stage": ["", "", "", "mapping"],
        "mean_abs_pct_error": [0.1, 0.3, 0.2, NAN],
        "first3_pct_inliers": [90.0, 94.0, 80.0, 60.0],
    })
    s = summarise(t, AxisInfo("v", "v", (1.0, 2.0, 3.0)), ["mean_abs_pct_error", "first3_pct_inliers"])
    assert list(s["n_cells"]) == [2, 2, 0] and list(s["n_failed"]) == [0, 1, 0]
    assert s.loc[0, "mean_abs_pct_error"] == pytest.approx(0.2)
    assert s.loc[0, "mean_abs_pct_error_sd"] == pytest.approx(math.sqrt(0.02))
    assert s.loc[1, "mean_abs_pct_error"] == pytest.approx(0.2)  # the failed cell is left out
    assert s.loc[1, "first3_pct_inliers"] == pytest.approx(70.0)  # early figures keep it
    assert s.loc[1, "failure"] == "mapping"
    assert math.isnan(s.loc[2, "mean_abs_pct_error"])


SWEEP = textwrap.dedent("""
    name: synth
    scene: {type: cuboid}
    capture: {angle_step: 30, resolution: [64, 48]}
    preprocess:
      - {op: clahe, clip_limit: [0, 1, 2, 3, 4]}
    seeds: [0, 1]
""")


@pytest.fixture
def results_dir(tmp_path):
    """A results folder as `harness sweep` writes it, with numbers made up so that clip 2 has
    the lowest error and is the balanced inlier peak, and clip 4 failed on every seed."""
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    rng = np.random.default_rng(0)
    err = {0: 0.5, 1: 0.3, 2: 0.1, 3: 0.4, 4: NAN}
    inl = {0: 90, 1: 94, 2: 97, 3: 93, 4: 95}
    matched = {0: 40, 1: 36, 2: 30, 3: 25, 4: 20}
    feats = {0: 1000, 1: 1400, 2: 2000, 3: 2500, 4: 3000}
    rows = []
    for i, clip in enumerate([0, 1, 2, 3, 4]):
        for seed in (0, 1):
            ok = clip != 4
            e = err[clip] + 0.01 * seed
            rows.append({"cell_id": f"{2 * i + seed:04d}-x", "seed": seed, "status": "ok" if ok else "failed",
                         "failure_stage": "" if ok else "mapping",
                         "failure_reason": "" if ok else "no initial pair",
                         "preprocess_0_clip_limit": float(clip),
                         "mean_abs_pct_error": e if ok else NAN,
                         "pct_error_x1": e if ok else NAN, "pct_error_z2": -e if ok else NAN,
                         "first3_features": feats[clip] + seed, "first3_putative": 10.0,
                         "first3_inliers": 9.0, "first3_pct_matched": matched[clip] + rng.normal(0, 0.1),
                         "first3_pct_inliers": inl[clip] + 0.1 * seed, "registered": 12 if ok else 0})
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    return tmp_path


def test_wilson_interval_hand_worked():
    # 2 of 3, z = 1.96: p = 2/3, denominator 1 + z^2/3 = 2.28053; centre (2/3 + z^2/6) / 2.28053
    # = 0.57308; half width 1.96 sqrt(2/27 + z^2/36) / 2.28053 = 0.36543.
    lo, hi = wilson_interval(2, 3)
    assert lo == pytest.approx(0.57308 - 0.36543, abs=2e-5) and hi == pytest.approx(0.57308 + 0.36543, abs=2e-5)
    # 0 of 4 is not the empty interval [0, 0]: the upper end is z^2 / (n + z^2) = 0.48990.
    assert wilson_interval(0, 4) == (0.0, pytest.approx(3.84146 / 7.84146, abs=1e-5))
    assert wilson_interval(4, 4)[1] == 1.0 and wilson_interval(4, 4)[0] == pytest.approx(1 - 0.48990, abs=1e-5)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(5, 4)


def test_friedman_permutation_hand_worked():
    # 2 seeds rank 3 settings alike: rank sums 2, 4, 6; Q = 12 / (2 * 3 * 4) * 56 - 3 * 2 * 4 = 4.
    # Holding seed 0's order, seed 1's 6 orders give sums of squared rank sums 56, 54, 54, 50,
    # 50, 48: only its own reaches 56, so p = 1 / 6.
    e = friedman_permutation([[0.1, 0.2, 0.3], [1.0, 2.0, 3.0]])
    assert (e.statistic, e.p_value, e.method, e.permutations) == (pytest.approx(4.0), pytest.approx(1 / 6), "exact", 6)
    # 3 seeds, 4 settings, one order: rank sums 3, 6, 9, 12, Q = 12 / 60 * 270 - 45 = 9; only
    # the arrangements where seeds 1 and 2 copy seed 0 reach it: p = 1 / 24^2.
    e = friedman_permutation([[1, 2, 3, 4], [5, 6, 7, 8], [0.1, 0.2, 0.3, 0.4]])
    assert e.statistic == pytest.approx(9.0) and e.p_value == pytest.approx(1 / 576)
    assert (e.n_settings, e.n_seeds) == (4, 3)
    # Opposite orders on two seeds: every setting's rank sum is 4, Q = 0 and every arrangement
    # reaches it.
    e = friedman_permutation([[1, 2, 3], [3, 2, 1]])
    assert e.statistic == pytest.approx(0.0) and e.p_value == 1.0


def test_friedman_permutation_matches_scipy_statistic_and_is_seeded():
    from scipy.stats import friedmanchisquare

    x = np.round(np.random.default_rng(3).random((3, 10)), 1)  # ties within seeds
    e = friedman_permutation(x)
    assert e.statistic == pytest.approx(friedmanchisquare(*x.T).statistic)
    assert e.method == "monte carlo" and e.permutations == 20000
    assert friedman_permutation(x) == e  # the same p on every run
    # A strong effect: every seed ranks the 10 settings alike.
    strong = friedman_permutation(np.tile(np.arange(10.0), (3, 1)) + np.array([[0], [5], [9]]))
    assert strong.p_value == pytest.approx(1 / 20001)
    # Nothing to test: one seed, two settings, a missing value, every setting tied on every seed.
    for bad in ([[1, 2, 3]], [[1, 2], [2, 1]], [[1, NAN, 3], [1, 2, 3]], [[1, 1, 1], [2, 2, 2]]):
        assert friedman_permutation(bad) is None


def test_pooled_agreement_leaves_out_what_cannot_be_compared():
    v = [SeedVerdict(0, 2.0, 2.0, True, 5), SeedVerdict(1, 1.0, 2.0, False, 4),
         SeedVerdict(2, None, 2.0, None, 0), SeedVerdict(0, 3.0, 3.0, True, 2)]
    a = pooled_agreement(v)
    assert (a.agree, a.compared) == (2, 3) and a.rate == pytest.approx(2 / 3)
    assert (a.low, a.high) == wilson_interval(2, 3)
    assert a.chance == pytest.approx((1 / 5 + 1 / 4 + 1 / 2) / 3)
    assert pooled_agreement([]).compared == 0 and math.isnan(pooled_agreement([]).rate)


def test_report_says_why_the_rule_is_silent_on_a_flat_line(results_dir):
    t = pd.read_csv(results_dir / "results.csv")
    t["first3_pct_inliers"] = 93.0
    t.to_csv(results_dir / "results.csv", index=False)
    a = analyze(results_dir)
    (axis,) = json.loads(a.summary.read_text())["axes"]
    assert axis["compromise_value"] is None and axis["agrees"] is None
    assert axis["seed_agreement"] == {"agree": 0, "compared": 0}
    assert "cannot be compared (first-three percent inliers is the same at every setting" in a.report.read_text()


def test_the_rule_is_judged_seed_by_seed(results_dir, capsys):
    """Seed 1's own lowest error moves to clip 1 while its statistics still favour clip 2: the
    seeds' mean still agrees, seed 0 agrees and seed 1 does not."""
    t = pd.read_csv(results_dir / "results.csv")
    t.loc[(t["seed"] == 1) & (t["preprocess_0_clip_limit"] == 1.0), "mean_abs_pct_error"] = 0.05
    t.to_csv(results_dir / "results.csv", index=False)
    a = analyze(results_dir)
    (axis,) = json.loads(a.summary.read_text())["axes"]
    assert axis["agrees"] is True
    assert [(s["seed"], s["compromise_value"], s["lowest_error_value"], s["agrees"]) for s in axis["per_seed"]] == [
        (0, 2.0, 2.0, True), (1, 2.0, 1.0, False)]
    # Clip 4 failed on every seed but had first-three statistics, so the rule could pick it: a
    # pick at random among the 5 settings agrees 1 in 5, not 1 in the 4 that were measured.
    assert axis["per_seed"][0]["n_settings"] == 5
    assert axis["seed_agreement"] == {"agree": 1, "compared": 2}
    # Clip 4 failed on every seed, so Friedman's test runs on clips 0-3. Ranks of clips 0-3:
    # seed 0 (0.5, 0.3, 0.1, 0.4) 4, 2, 1, 3; seed 1 (0.51, 0.05, 0.11, 0.41) 4, 1, 2, 3. Rank
    # sums 8, 3, 3, 6: Q = 12 / (2 * 4 * 5) * 118 - 3 * 2 * 5 = 5.4.
    effect = axis["setting_effect"]
    assert axis["setting_effect_left_out"] == [4.0]
    assert (effect["n_settings"], effect["n_seeds"], effect["method"]) == (4, 2, "exact")
    assert effect["statistic"] == pytest.approx(5.4)
    # Sum of squared rank sums = 30 + 30 + 2 (seed 0's ranks . seed 1's): 118 needs a dot product
    # of 29 or 30, i.e. seed 1 ordered as seed 0 or one adjacent swap away: 4 of 24 orders.
    assert effect["p_value"] == pytest.approx(4 / 24)
    assert "Friedman's test over the 4 settings measured on all 2 seeds (seeds as blocks; left out, a seed " \
           "failed there: 4): chi-square 5.40" in a.report.read_text()
    assert "agrees on 1 of 2 (Wilson 95 % interval 9-91 %; a pick at random would agree 20 %" in a.report.read_text()
    out = results_dir / "agreement.md"
    assert main(["-q", "evaluate", "agreement", str(results_dir / "analysis"),
                 str(results_dir / "analysis" / "summary.json"), "--out", str(out)]) == 0
    text = out.read_text()
    # Named by its results folder (an analysis/ folder's parent) and its sweep.
    assert f"| {results_dir.name} | synth | `preprocess[0].clip_limit` | 1 | 2 | 1 | no |" in text
    assert "in **2 of 4** trials (50 %, Wilson 95 % interval 15-85 %)" in text
    # Not what analyze writes: said, exit 2, nothing written.
    for bad in ("{not json", '{"cells": 1, "axes": [{"axis": "a", "group": {}, "per_seed": [{"seed": 0}]}]}', "[1, 2]"):
        (results_dir / "bad.json").write_text(bad)
        out.unlink(missing_ok=True)
        assert main(["evaluate", "agreement", str(results_dir / "bad.json"), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "bad.json" in err and "Traceback" not in err
        assert not out.exists()
    # A setting without a row on some seed (what a race dropped) was not run there, not failed:
    # the test leaves it out and says which.
    t = t[~((t["seed"] == 1) & (t["preprocess_0_clip_limit"] == 3.0))]
    t.to_csv(results_dir / "results.csv", index=False)
    a = analyze(results_dir)
    (axis,) = json.loads(a.summary.read_text())["axes"]
    assert axis["setting_effect_left_out"] == [4.0] and axis["setting_effect_not_run"] == [3.0]
    assert axis["setting_effect"]["n_settings"] == 3
    assert "(seeds as blocks; left out, a seed failed there: 4; left out, not run on every seed: 3)" in a.report.read_text()


def test_load_results_reads_axes(results_dir):
    r = load_results(results_dir)
    assert [a.column for a in r.axes] == ["preprocess_0_clip_limit"]
    assert r.axes[0].values == (0.0, 1.0, 2.0, 3.0, 4.0) and r.axes[0].numeric


def test_analyze_writes_report_summary_and_figures(results_dir):
    a = analyze(results_dir)
    summary = json.loads(a.summary.read_text())
    (axis,) = summary["axes"]
    assert axis["lowest_error_value"] == 2.0
    assert axis["compromise_value"] == 2.0 and axis["agrees"] is True
    assert axis["error_difference"] == pytest.approx(0.0)
    assert set(axis["inlier_peak_values"]) == {2.0, 4.0}
    failed = [s for s in axis["settings"] if s["value"] == 4.0][0]
    assert failed["n_failed"] == 2 and failed["mean_abs_pct_error"] is None  # NaN as null
    rho = {c["statistic"]: c for c in summary["spearman"]}
    assert rho["first3_pct_inliers"]["n_cells"] == 8
    assert rho["first3_pct_inliers"]["rho"] < -0.8  # made up: more inliers, less error
    text = a.report.read_text()
    assert "**agree**" in text and "2 × mapping: no initial pair" in text
    for kind in ("paper", "early"):
        for ext in ("png", "pdf"):
            f = a.report.parent / "figures" / f"{kind}_preprocess_0_clip_limit.{ext}"
            assert f.exists() and f.stat().st_size > 1000
        assert f"figures/{kind}_preprocess_0_clip_limit.png" in text


def test_two_axes_give_panels_and_a_heat_map(tmp_path):
    (tmp_path / "sweep.yaml").write_text(SWEEP.replace("angle_step: 30", "angle_step: [30, 45]"))
    rows = []
    for step in (30.0, 45.0):
        for clip in (0.0, 1.0, 2.0, 3.0, 4.0):
            for seed in (0, 1):
                ok = not (step == 45.0 and clip == 4.0)
                rows.append({"cell_id": f"{len(rows):04d}-x", "seed": seed, "status": "ok" if ok else "failed",
                             "failure_stage": "" if ok else "mapping", "failure_reason": "",
                             "capture_angle_step": step, "preprocess_0_clip_limit": clip,
                             "mean_abs_pct_error": (0.1 * clip + step / 100) if ok else NAN,
                             "first3_pct_inliers": 90 - clip, "first3_pct_matched": 30 + clip,
                             "first3_features": 1000 + 10 * clip})
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    assert main(["plot", str(tmp_path)]) == 0
    figs = {p.name for p in (tmp_path / "analysis" / "figures").iterdir()}
    assert "heatmap_capture_angle_step_preprocess_0_clip_limit.png" in figs
    assert {"paper_capture_angle_step.pdf", "early_preprocess_0_clip_limit.png"} <= figs
    summary = json.loads(analyze(tmp_path).summary.read_text())
    by_axis = [a for a in summary["axes"] if a["column"] == "preprocess_0_clip_limit"]
    assert [a["group"] for a in by_axis] == [{"capture.angle_step": 30.0}, {"capture.angle_step": 45.0}]
    assert all(a["lowest_error_value"] == 0.0 for a in by_axis)


def test_plot_on_a_folder_that_is_not_results_is_a_clear_error(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    assert "results.csv: not found" in capsys.readouterr().err


def test_a_zip_group_is_one_axis_of_combinations(tmp_path):
    """Table I: kernel 1, 3, 3 zipped with factor 1, 0.7, 0.7 and clip 0, 0, 1.5: three settings,
    although the first parameter repeats."""
    (tmp_path / "sweep.yaml").write_text(textwrap.dedent("""
        name: transfer
        scene: {type: cuboid}
        preprocess:
          - {op: convolution, kernel: [1, 3, 3]}
          - {op: resize, factor: [1.0, 0.7, 0.7]}
          - {op: clahe, clip_limit: [0, 0, 1.5]}
        zip: [["preprocess[0].kernel", "preprocess[1].factor", "preprocess[2].clip_limit"]]
    """))
    pd.DataFrame({"cell_id": ["0000-a", "0001-b", "0002-c"], "seed": [0] * 3, "status": ["ok"] * 3, "failure_stage": [""] * 3, "failure_reason": [""] * 3,
                  "preprocess_0_kernel": [1, 3, 3], "preprocess_1_factor": [1.0, 0.7, 0.7],
                  "preprocess_2_clip_limit": [0.0, 0.0, 1.5], "mean_abs_pct_error": [3.0, 2.0, 1.0],
                  "first3_pct_inliers": [90, 91, 92], "first3_pct_matched": [30, 31, 32],
                  "first3_features": [100, 200, 300]}).to_csv(tmp_path / "results.csv", index=False)
    r = load_results(tmp_path)
    (axis,) = r.axes
    assert axis.values == ("1 | 1 | 0", "3 | 0.7 | 0", "3 | 0.7 | 1.5")
    (axis_summary,) = json.loads(analyze(tmp_path).summary.read_text())["axes"]
    assert axis_summary["lowest_error_value"] == "3 | 0.7 | 1.5"
    assert [s["n_cells"] for s in axis_summary["settings"]] == [1, 1, 1]
    names = {p.name for p in (tmp_path / "analysis" / "figures").iterdir() if p.suffix == ".png"}
    assert "paper_preprocess_0_kernel+preprocess_1_factor+preprocess_2_clip_limit.png" in names
    assert all(" " not in n and "|" not in n for n in names)
    report = (tmp_path / "analysis" / "report.md").read_text()
    assert "(figures/paper_preprocess_0_kernel+preprocess_1_factor+preprocess_2_clip_limit.png)" in report
    # A combination is one table cell: its bars are escaped, so every row has the header's 6 cells.
    row = next(line for line in report.splitlines() if line.startswith("| 3 \\| 0.7 \\| 1.5 |"))
    assert len(row.replace("\\|", "").strip("|").split("|")) == 6


def test_a_labelled_axis_is_named_by_its_labels_in_every_sentence_and_the_printed_summary(tmp_path, capsys):
    """Table I's rows named by the sweep's labels: the report's table did, its sentences (lowest,
    rule, seed by seed, equivalence set) and `harness analyze`'s lines said '1 | 1 | 0'."""
    (tmp_path / "sweep.yaml").write_text(textwrap.dedent("""
        name: transfer
        scene: {type: cuboid}
        preprocess:
          - {op: convolution, kernel: [1, 3, 3]}
          - {op: resize, factor: [1.0, 1.0, 0.7]}
        zip: [["preprocess[0].kernel", "preprocess[1].factor"]]
        labels: {"preprocess[0].kernel": [unfiltered, sharpened, "sharpened + resized"]}
        seeds: [0, 1]
    """))
    rows = [{"cell_id": f"{2 * i + s:04d}-x", "seed": s, "status": "ok", "failure_stage": "", "failure_reason": "",
             "preprocess_0_kernel": k, "preprocess_1_factor": f, "mean_abs_pct_error": e + 0.01 * s,
             "first3_pct_inliers": inl, "first3_pct_matched": 30.0, "first3_features": 100.0 * (i + 1)}
            for i, (k, f, e, inl) in enumerate([(1, 1.0, 0.2, 90), (3, 1.0, 0.5, 95), (3, 0.7, 0.9, 92)])
            for s in (0, 1)]
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    assert main(["analyze", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "lowest mean |%E| at unfiltered (0.205 %); the rule picks sharpened (disagrees)" in printed
    report = (tmp_path / "analysis" / "report.md").read_text()
    assert "- Lowest mean |%E|: unfiltered (0.205 %)." in report
    assert "- Compromise rule picks sharpened (mean |%E| 0.505 %)" in report
    assert "seed 0: sharpened vs unfiltered; seed 1: sharpened vs unfiltered." in report
    assert "1 \\| 1" not in report.split("## Spearman")[0].split("|---|")[-1]  # no raw value in the sentences
    (axis,) = json.loads((tmp_path / "analysis" / "summary.json").read_text())["axes"]
    assert [s["label"] for s in axis["settings"]] == ["unfiltered", "sharpened", "sharpened + resized"]


def test_every_setting_keeps_the_failed_cells_apart_from_those_not_run(results_dir):
    """The matrix a rule's regret is read from: clip 4 failed on both seeds (NaN, failed), clip 3
    was not run on seed 1 (NaN, not failed), the rest read the table."""
    from harness.analysis.findings import every_setting
    from harness.analysis.load import groups

    t = pd.read_csv(results_dir / "results.csv")
    t[~((t["seed"] == 1) & (t["preprocess_0_clip_limit"] == 3.0))].to_csv(results_dir / "results.csv", index=False)
    r = load_results(results_dir)
    ((_, sub),) = list(groups(r, r.axes[0]))
    values, errors, failed = every_setting(sub, r.axes[0], [0, 1])
    assert values == [0.0, 1.0, 2.0, 3.0, 4.0]
    np.testing.assert_allclose(errors, [[0.5, 0.3, 0.1, 0.4, NAN], [0.51, 0.31, 0.11, NAN, NAN]])
    assert failed.tolist() == [[False, False, False, False, True], [False, False, False, False, True]]
