"""The figures' layout on hand-made tables: points drawn where they are, failures in their own
colour with a legend entry, each subject on its own scale, far points cut and marked, readable
labels for zipped conditions, no text under 6 pt; and the pure helpers on hand-worked numbers."""

import math
import textwrap

import matplotlib
import numpy as np
import pandas as pd
import pytest

from harness.analysis.load import load_results
from harness.analysis.plot import (
    FAILED_COLOR,
    MIN_FONT_PT,
    caption,
    dodge_offsets,
    early_figure,
    paper_figure,
    symlog_threshold,
    t_interval,
)
from harness.analysis.significance import spearman

NAN = math.nan


def test_t_interval_hand_worked():
    # [1, 2, 3]: mean 2, sd 1, t(0.975, 2 df) = 4.302653; half-width 4.302653 / sqrt(3).
    mean, half, n = t_interval([1, 2, 3, NAN])
    assert (mean, n) == (2.0, 3) and half == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)
    assert t_interval([5.0])[:2] == (5.0, pytest.approx(NAN, nan_ok=True)) and t_interval([])[2] == 0


def test_dodge_is_a_fraction_of_the_axis_range_not_of_the_gaps():
    # 15 and 30 degrees, 3 series: 0.012 x 15 = 0.18 degrees apart.
    assert dodge_offsets([15, 30], 3) == pytest.approx([-0.18, 0.0, 0.18])
    assert dodge_offsets([0.3, 0.5, 1.0], 1) == pytest.approx([0.0])


def test_a_far_point_gets_a_symmetric_log_axis_and_an_even_spread_does_not():
    # 0, 0.25, ..., 2 and 27: the 75th percentile of |value| is 1.5 + 0.75 x 0.25 = 1.6875 (numpy's
    # linear percentiles); 27 > 8 x 1.6875, so linear within 1.5 x 1.6875 = 2.53, to one digit: 3.
    values = [0.25 * k for k in range(9)] + [27.0]
    assert symlog_threshold(values) == 3.0
    assert symlog_threshold([-2, -1, 0, 1, 2, 1.5]) is None  # signed errors either side of zero
    assert symlog_threshold([0.1, 27]) is None  # too short to have a bulk


def _folder(tmp_path, sweep: str, rows: list[dict]):
    (tmp_path / "sweep.yaml").write_text(textwrap.dedent(sweep))
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    return load_results(tmp_path)


def _row(i, seed, ok=True, **kw):
    base = {"cell_id": f"{i:04d}-x", "seed": seed, "status": "ok" if ok else "failed",
            "failure_stage": "" if ok else "mapping", "failure_reason": "" if ok else "no initial pair",
            "first3_pct_inliers": 90.0, "first3_pct_matched": 30.0, "first3_features": 1000.0,
            "first3_putative": 400.0, "first3_inliers": 350.0}
    return {**base, **kw}


def _angles(tmp_path, failed_at=None):
    rows = []
    for step in (15.0, 30.0, 45.0):
        for seed in (0, 1, 2):
            ok = step != failed_at
            rows.append(_row(len(rows), seed, ok, capture_angle_step=step,
                             mean_abs_pct_error=(step / 10 + 0.1 * seed) if ok else NAN,
                             pct_error_ab=(step / 10) if ok else NAN))
    return _folder(tmp_path, """
        name: angles
        scene: {type: cuboid}
        capture: {angle_step: [15, 30, 45]}
        seeds: [0, 1, 2]
    """, rows)


def _line(ax, label):
    for line in ax.get_lines():
        if line.get_label() == label:
            return line
    for container in ax.containers:  # an errorbar's data line
        if container.get_label() == label:
            return container.lines[0]
    raise AssertionError(f"no {label!r} in {[line.get_label() for line in ax.get_lines()]}")


def test_a_15_degree_point_is_drawn_at_15_degrees_with_its_seeds_and_interval(tmp_path):
    r = _angles(tmp_path)
    fig = paper_figure(r, r.axes[0])
    top = fig.axes[0]
    mean = _line(top, "mean |%E| (95 % interval)")
    assert list(mean.get_xdata()) == [15.0, 30.0, 45.0]
    assert mean.get_ydata() == pytest.approx([1.6, 3.1, 4.6])  # mean of step/10 + 0, 0.1, 0.2
    seeds = [line for line in top.get_lines() if line.get_label() == "mean |%E|, each seed"]
    assert sorted(float(x) for line in seeds for x in line.get_xdata()) == [15.0] * 3 + [30.0] * 3 + [45.0] * 3
    # One length's series is dodged by 0.012 x 30 degrees at most, never towards the next value.
    length = _line(top, "ab")
    assert np.all(np.abs(np.asarray(length.get_xdata()) - [15, 30, 45]) <= 0.012 * 30 + 1e-9)
    # Three stacked panels share the x axis: matching and counts at the same positions.
    assert list(_line(fig.axes[1], "% inliers").get_xdata()) == [15.0, 30.0, 45.0]
    assert list(_line(fig.axes[2], "putative matches").get_xdata()) == [15.0, 30.0, 45.0]


def test_a_failure_has_its_own_colour_and_legend_entry(tmp_path):
    r = _angles(tmp_path, failed_at=45.0)
    fig = paper_figure(r, r.axes[0])
    cycle = [matplotlib.colors.to_hex(c) for c in matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]]
    assert FAILED_COLOR.lower() not in cycle
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert "failed (every seed)" in labels
    handle = legend.legend_handles[labels.index("failed (every seed)")]
    assert matplotlib.colors.to_hex(handle.get_color()) == FAILED_COLOR.lower()
    cross = _line(fig.axes[0], "failed (every seed)")
    assert list(cross.get_xdata()) == [45.0]


def test_each_subject_has_its_own_scale(tmp_path):
    rows = []
    for scene, scale in (("cuboid", 0.02), ("dragonfly", 2.5)):
        for clip in (0.0, 1.0, 2.0):
            for seed in (0, 1):
                rows.append(_row(len(rows), seed, scene=scene, preprocess_0_clip_limit=clip,
                                 mean_abs_pct_error=scale * (1 + clip / 10 + seed / 20)))
    r = _folder(tmp_path, """
        name: subjects
        scene: [{type: cuboid}, {type: dragonfly}]
        preprocess: [{op: clahe, clip_limit: [0, 1, 2]}]
        seeds: [0, 1]
    """, rows)
    axis = next(a for a in r.axes if a.column == "preprocess_0_clip_limit")
    fig = paper_figure(r, axis)
    left, right = fig.axes[0], fig.axes[1]  # the top row: one column per subject
    assert "cuboid" in left.get_title() and "dragonfly" in right.get_title()
    assert left.get_ylim()[1] < 0.1 < 2.0 < right.get_ylim()[1]


def test_one_far_point_leaves_the_rest_readable_and_stays_where_it_is(tmp_path):
    rows = []
    for step in (3.0, 6.0, 9.0, 12.0, 15.0):
        for seed in (0, 1, 2):
            rows.append(_row(len(rows), seed, capture_angle_step=step,
                             mean_abs_pct_error=27.0 if (step, seed) == (3.0, 0) else 0.5 + step / 30 + seed / 50))
    r = _folder(tmp_path, """
        name: angles
        scene: {type: cuboid}
        capture: {angle_step: [3, 6, 9, 12, 15]}
        seeds: [0, 1, 2]
    """, rows)
    fig = paper_figure(r, r.axes[0])
    top = fig.axes[0]
    assert top.get_yscale() == "symlog"
    seeds = [y for line in top.get_lines() if line.get_label() == "mean |%E|, each seed" for y in line.get_ydata()]
    assert 27.0 in seeds  # drawn at its value, not clipped or moved
    assert top.get_ylim()[1] >= 27.0
    (legend,) = fig.legends  # the axis's scale is said in the legend, not over the points
    assert any("linear within ±" in t.get_text() for t in legend.get_texts()) and not top.texts


def test_zipped_conditions_get_their_labels_categorical_ticks_and_no_trend_line(tmp_path):
    rows = [_row(i, 0, preprocess_0_kernel=k, preprocess_1_factor=f, mean_abs_pct_error=e)
            for i, (k, f, e) in enumerate(((1, 1.0, 3.0), (3, 0.7, 2.0), (3, 0.5, 1.0)))]
    r = _folder(tmp_path, """
        name: table1
        scene: {type: cuboid}
        preprocess:
          - {op: convolution, kernel: [1, 3, 3]}
          - {op: resize, factor: [1.0, 0.7, 0.5]}
        zip: [["preprocess[0].kernel", "preprocess[1].factor"]]
        labels: {"preprocess[0].kernel": [unfiltered, sharpen, "sharpen + resize"]}
    """, rows)
    (axis,) = r.axes
    fig = paper_figure(r, axis)
    bottom = fig.axes[-1]
    assert [t.get_text() for t in bottom.get_xticklabels()] == ["unfiltered", "sharpen", "sharpen + resize"]
    assert bottom.get_xlabel() == "kernel | factor"
    assert _line(fig.axes[0], "mean |%E|").get_linestyle() == "None"  # one seed: no interval, none claimed


def test_no_text_is_smaller_than_6_pt_and_the_early_figure_reports_spearman(tmp_path):
    r = _angles(tmp_path, failed_at=45.0)
    for fig in (paper_figure(r, r.axes[0]), early_figure(r, r.axes[0])):
        sizes = [t.get_fontsize() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
        assert sizes and min(sizes) >= MIN_FONT_PT
    early = early_figure(r, r.axes[0])
    ok = r.table[r.table["status"] == "ok"]
    rho, p, _ = spearman(ok["first3_features"], ok["mean_abs_pct_error"])
    assert math.isnan(rho)  # constant features: no correlation to report
    assert early.axes[0].get_title().startswith("rho –")


def test_the_caption_says_what_the_bars_are_and_that_seeds_share_renders(tmp_path):
    text = caption(_angles(tmp_path))
    assert "95 % t-interval" in text and "n = 3" in text and "share" not in text.split("(")[0]
    assert "one render set shared by every seed" in text and "not independent trials" in text


def test_the_caption_says_when_the_seeds_are_independent_trials(tmp_path):
    import dataclasses

    results = _angles(tmp_path)
    table = results.table.assign(trial_vary="placement start_angle lights texture sensor")
    text = caption(dataclasses.replace(results, table=table))
    assert "independent trial" in text and "not independent" not in text and "and the sensor" in text
    some = caption(dataclasses.replace(results, table=results.table.assign(trial_vary="lights")))
    assert "not independent trials" in some and "draw only lights" in some


def test_the_resolution_line_says_what_the_seeds_are_as_trials(tmp_path):
    import numpy as np

    from harness.analysis.conclude import conclude, conclusion_lines
    from harness.analysis.plot import scatter_note, seed_kind

    t = _angles(tmp_path).table
    kinds = {"shared": t, "partial": t.assign(trial_vary="lights sensor"),
             "independent": t.assign(trial_vary="placement start_angle lights texture"),
             "photographs": t.assign(photos_given="/x")}
    assert {k: seed_kind(v) for k, v in kinds.items()} == {k: k for k in kinds}
    assert seed_kind(t.assign(trial_vary="sensor")) == "shared"  # the sensor alone is the default seed
    c = conclude([0, 1], np.array([[1.0, 1.2], [1.1, 1.2], [0.9, 1.3]]), True, {0: 0, 1: 0, 2: 1})
    lines = {k: "\n".join(conclusion_lines(c, str, scatter=scatter_note(v))) for k, v in kinds.items()}
    assert "(the seeds are independent trials of the set-up)" in lines["independent"]
    assert "share the photographs" in lines["photographs"] and "share renders" in lines["shared"]
    assert "share renders" not in lines["independent"] + lines["photographs"] + lines["partial"]


def test_symlog_ticks_are_plain_numbers_linear_inside_and_1_2_5_beyond():
    from harness.analysis.plot import symlog_ticks

    assert symlog_ticks(2.0, -5.0, 27.0) == [-5.0, -2.0, -1.0, 0.0, 1.0, 2.0, 5.0, 10.0, 20.0]
    assert symlog_ticks(0.5, 0.0, 3.0) == [-0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 2.0]


def test_crowded_symlog_ticks_give_way_decades_last():
    from harness.analysis.figstyle import spaced_ticks, tick_rank

    assert [tick_rank(v, 3.0) for v in (0.0, 3.0, -3.0, 1.5, 10.0, -100.0, 5.0, 20.0)] == [0, 0, 0, 2, 1, 1, 3, 3]
    # Places 10 apart but 20 and 10 only 4 apart, 5 and 3 only 3: with a gap of 5, 20 and 5 give way.
    ticks, places = [0.0, 1.5, 3.0, 5.0, 10.0, 20.0], [0.0, 10.0, 20.0, 23.0, 30.0, 34.0]
    kept = spaced_ticks(ticks, places, [tick_rank(v, 3.0) for v in ticks], 5.0)
    assert kept == [0.0, 1.5, 3.0, 10.0]
    assert spaced_ticks(ticks, places, [tick_rank(v, 3.0) for v in ticks], 0.0) == ticks


def test_a_short_panel_reaching_far_labels_no_two_ticks_on_top_of_each_other():
    import matplotlib.pyplot as plt

    from harness.analysis.figstyle import MIN_FONT_PT, symlog_axis

    fig, ax = plt.subplots(figsize=(3.5, 1.2), dpi=100)
    ax.plot([0, 1, 2], [-55.0, 0.5, 22.0])
    symlog_axis(ax, 3.0, -55.0, 22.0)
    fig.canvas.draw()
    ticks = [v for v in ax.get_yticks() if ax.get_ylim()[0] <= v <= ax.get_ylim()[1]]
    y = np.sort(ax.transData.transform(np.column_stack([np.zeros(len(ticks)), ticks]))[:, 1])
    assert {0.0, 3.0, -3.0} <= set(ticks) and min(np.diff(y)) >= MIN_FONT_PT * 100 / 72
    plt.close(fig)


def test_every_kth_thins_labels_until_they_do_not_overlap():
    from harness.analysis.figstyle import every_kth

    # Labels 30 wide at 0, 20, 40, 60: neighbours need 30 + 2 apart, every other is 40 apart.
    assert every_kth([0.0, 20.0, 40.0, 60.0], [30.0] * 4, 2.0) == 2
    assert every_kth([0.0, 20.0, 40.0, 60.0], [10.0] * 4, 2.0) == 1
    assert every_kth([0.0, 5.0, 10.0], [30.0] * 3, 2.0) == 3 and every_kth([], [], 1.0) == 1


def test_the_early_legend_goes_under_the_panels_past_six_entries(tmp_path):
    r = _angles(tmp_path)
    few = early_figure(r, r.axes[0])
    assert not few.legends and few.axes[5].get_legend() is not None  # three angles: in the empty panel
    many = r.table.assign(capture_angle_step=[float(3 * k) for k in range(len(r.table))])
    import dataclasses

    from harness.analysis.load import AxisInfo

    axis = dataclasses.replace(r.axes[0], values=sorted(many["capture_angle_step"].unique().tolist()))
    assert isinstance(axis, AxisInfo)
    fig = early_figure(dataclasses.replace(r, table=many), axis)
    (legend,) = fig.legends
    assert len(legend.get_texts()) == 9 and fig.axes[5].get_legend() is None
    assert fig.get_figheight() > few.get_figheight()
