"""Search by Optuna's TPE sampler (harness sweep --search tpe, issue 32): the space follows the
grid, the search is deterministic and resumes from what was measured, it beats a random pick
of as many settings on a known objective, and a sweep run this way writes the usual table."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from harness.analysis.tpe import FAILED_BEFORE_ANY, random_search, space_of, tpe_search
from harness.cli import main


def _axis(path, values):
    return [((path, v),) for v in values]


def test_the_space_follows_the_grid():
    factorial = [(("capture.angle_step", a), ("preprocess[0].op", op)) for a in (3, 6, 9) for op in ("a", "b")]
    space = space_of(factorial)
    assert [(d.name, d.n, d.ordered) for d in space.dims] == [("capture.angle_step", 3, True),
                                                               ("preprocess[0].op", 2, False)]
    assert space.setting({"capture.angle_step": 2, "preprocess[0].op": 1}) == 5
    zipped = [(("k", 1), ("f", 1.0)), (("k", 3), ("f", 0.7)), (("k", 3), ("f", 0.5))]  # not every combination
    assert [(d.name, d.n, d.ordered) for d in space_of(zipped).dims] == [("setting", 3, False)]
    fixed = [(("k", 1), ("s", 0.5)), (("k", 3), ("s", 0.5))]  # an axis of one value is no dimension
    assert [d.name for d in space_of(fixed).dims] == ["k"]


def _bowl(n, best):
    return lambda s: 1.0 + (s - best) ** 2 / n


def test_the_search_is_deterministic_and_measures_each_setting_once():
    space = space_of(_axis("preprocess[0].factor", [round(0.05 * (i + 1), 2) for i in range(20)]))
    calls = []

    def measure(s):
        calls.append(s)
        return _bowl(20, 13)(s)

    a = tpe_search(space, measure, budget=8, seed=3)
    assert len(calls) == len(set(calls)) == 8 and a.stop_reason == "budget spent"
    b = tpe_search(space, _bowl(20, 13), budget=8, seed=3)
    assert [t.setting for t in a.trials] == [t.setting for t in b.trials]
    assert [t.setting for t in tpe_search(space, _bowl(20, 13), budget=8, seed=4).trials] != \
        [t.setting for t in a.trials]
    assert a.best == min(a.measured, key=_bowl(20, 13))


def test_a_stopped_search_resumes_as_if_never_stopped():
    """The values come from what was measured (the table, here a dict): a search stopped at 4
    settings and started again with 9 measures only the 5 new ones and follows the
    uninterrupted search trial for trial."""
    space = space_of(_axis("capture.angle_step", [3, 6, 9, 12, 15, 18, 21, 24, 27, 30, 33, 36]))
    table, runs = {}, []

    def from_table(s):
        if s not in table:
            runs.append(s)
            table[s] = _bowl(12, 4)(s)
        return table[s]

    tpe_search(space, from_table, budget=4, seed=0)
    assert len(runs) == 4
    resumed = tpe_search(space, from_table, budget=9, seed=0)
    assert len(runs) == 9
    whole = tpe_search(space, _bowl(12, 4), budget=9, seed=0)
    assert [(t.setting, t.value) for t in resumed.trials] == [(t.setting, t.value) for t in whole.trials]


def test_it_lands_near_the_best_more_often_than_a_random_pick_of_as_many():
    """30 ordered settings, a smooth bowl with its bottom at 21, 10 settings measured, 40 seeds:
    TPE's pick is the bottom or a neighbour in 36 (as measured with Optuna 5.1), 10 settings
    drawn at random hold one in 1 - C(27,10)/C(30,10) = 75 % (30 of these 40 draws). The bottom
    itself it finds barely more often than chance (17 against 16): with so few trials TPE mostly
    narrows the region."""
    space = space_of(_axis("preprocess[0].kernel", list(range(30))))
    f = _bowl(30, 21)
    tpe = [tpe_search(space, f, budget=10, seed=s).best for s in range(40)]
    rng = np.random.default_rng(0)
    rand = [min(random_search(30, 10, rng), key=f) for _ in range(40)]
    near = sum(abs(b - 21) <= 1 for b in tpe)
    assert near >= 34 and near > sum(abs(b - 21) <= 1 for b in rand)
    assert sum(b == 21 for b in tpe) >= sum(b == 21 for b in rand)


def test_a_failed_setting_counts_as_the_worst_met():
    space = space_of(_axis("capture.angle_step", [3, 6, 9, 12, 15, 18]))
    result = tpe_search(space, lambda s: math.nan if s >= 4 else 1.0 + s, budget=6, seed=0)
    assert result.stop_reason == "every setting measured" and result.best == 0
    for t in result.trials:
        assert t.value == (t.error if math.isfinite(t.error) else
                           max([u.error for u in result.trials[:t.number + 1] if math.isfinite(u.error)],
                               default=FAILED_BEFORE_ANY))
    every = tpe_search(space, lambda s: math.nan, budget=3, seed=0)
    assert every.best is None and {t.value for t in every.trials} == {FAILED_BEFORE_ANY}


def test_a_tpe_search_needs_settings_and_a_budget_of_whole_settings(tmp_path, capsys):
    base = ["sweep", "quick", "--search", "tpe", "--out", str(tmp_path / "o"), "--cache", str(tmp_path / "c")]
    assert main([*base, "--set", "capture.angle_step=30", "--set", "preprocess=[]"]) == 2
    assert "nothing to search" in capsys.readouterr().err
    assert main([*base, "--search-budget", "0"]) == 2
    err = capsys.readouterr().err
    assert "--search-budget 0" in err and "Traceback" not in err
    assert main([*base, "--search-seed", "-1"]) == 2
    assert "--search-seed -1" in capsys.readouterr().err
    assert main([*base, "--search-points", "dense"]) == 2
    assert "does not run the dense stage" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing written


def test_a_search_compares_the_dense_error_where_every_cell_has_a_dense_cloud():
    import argparse

    from harness.cli.commands import _search_metric
    from harness.sweep.parser import load_sweep

    dense = load_sweep("resolution")
    args = argparse.Namespace(search_points="auto")
    assert _search_metric(args, dense) == "dense_mean_abs_pct_error"
    assert _search_metric(argparse.Namespace(search_points="sparse"), dense) == "mean_abs_pct_error"
    assert _search_metric(args, load_sweep("quick")) == "mean_abs_pct_error"


@pytest.mark.slow
def test_a_sweep_searched_by_tpe_writes_the_table_and_resumes(tmp_path, capsys):
    """failure-demo over 2 seeds and 4 angles (one failing), budget 4 cells: two settings, each on
    both seeds; started again it runs nothing; the analysis says it was searched."""
    args = ["sweep", "failure-demo", "--set", "seeds=[0, 1]", "--set", "capture.angle_step=[15, 30, 45, 90]",
            "--set", "capture.resolution=[320, 240]", "--set", "capture.spp=4", "--search", "tpe",
            "--search-budget", "4", "--out", str(tmp_path / "out"), "--cache", str(tmp_path / "cache"), "--no-progress"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "TPE search budget spent" in out and "2 of 4 settings on 2 seed(s) (4 of 8 cells)" in out
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    assert len(table) == 4 and table.groupby("angle_step")["seed"].nunique().eq(2).all()
    doc = json.loads((tmp_path / "out" / "search.json").read_text())
    assert doc["search"] == "tpe" and doc["cells"] == 4 and doc["grid_cells"] == 8
    assert sum(t["measured_now"] for t in doc["trials"]) == 2
    assert main(args) == 0
    assert "(4 of 8 cells)" in capsys.readouterr().out and len(pd.read_csv(tmp_path / "out" / "results.csv")) == 4
    assert main(["-q", "analyze", str(tmp_path / "out")]) == 0
    report = (tmp_path / "out" / "analysis" / "report.md").read_text()
    assert "This table was made by a TPE search (`search.json`): 4 of the grid's 8 cells" in report


def test_a_search_begun_with_another_optuna_or_seed_is_warned_of_on_resume(tmp_path):
    """Its suggestions depend on Optuna's version and the seed: a search started again under
    others is a different search, and says so; a foreign or broken search.json says nothing."""
    from harness.analysis.tpe import resume_warnings
    from harness.store.layout import Layout

    layout = Layout(tmp_path, tmp_path / "cache")
    assert resume_warnings(layout, 0, "4.5.0") == []  # nothing begun
    (tmp_path / "search.json").write_text(json.dumps({"search": "tpe", "optuna": "4.1.0", "seed": 0}))
    assert resume_warnings(layout, 0, "4.1.0") == []
    (warning,) = resume_warnings(layout, 0, "4.5.0")
    assert "begun with Optuna 4.1.0 and goes on with 4.5.0" in warning and "reused" in warning
    (warning,) = resume_warnings(layout, 3, "4.1.0")
    assert "--search-seed 0 and goes on with 3" in warning
    assert len(resume_warnings(layout, 3, "4.5.0")) == 2
    (tmp_path / "search.json").write_text(json.dumps({"search": "race", "optuna": "1"}))
    assert resume_warnings(layout, 3, "4.5.0") == []  # a race's rounds: not this search
    (tmp_path / "search.json").write_text("[" * 100000)
    assert resume_warnings(layout, 3, "4.5.0") == []
