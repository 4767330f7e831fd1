"""The documentation cannot drift from the code: every option, operation parameter and column has
a description, every column of every committed results table is in the registry, and the
committed reference pages are what the code generates (the docs build regenerates them)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from harness.cli.reference import columns_markdown, commands_markdown, options_markdown, undocumented
from harness.engine.columns import describe

ROOT = Path(__file__).resolve().parents[1]


def test_every_option_parameter_and_column_has_a_description():
    assert undocumented() == []


def _committed_columns() -> set[str]:
    columns = set()
    for table in (ROOT / "docs" / "results").rglob("results.csv"):
        with open(table, newline="") as f:
            columns |= set(next(csv.reader(f)))
    return columns


def test_every_committed_tables_column_is_in_the_registry():
    columns = _committed_columns()
    assert len(columns) > 200  # the committed tables are found
    assert sorted(c for c in columns if describe(c) is None) == []
    assert describe("no_such_column") is None  # the registry can refuse


def test_every_committed_table_loads_from_its_own_folder_on_any_machine():
    """Each committed results folder carries its grid (grid.json), so reading it needs none of the
    inputs its sweep.yaml names where they were (a mesh or photographs in another checkout)."""
    from harness.analysis.load import load_results

    tables = sorted((ROOT / "docs" / "results").rglob("results.csv"))
    assert len(tables) > 25
    for table in tables:
        assert (table.parent / "grid.json").is_file(), table.parent
        r = load_results(table.parent)
        assert len(r.table) > 0 and r.sweep.name, table.parent


def test_a_folder_without_its_grid_says_why_its_sweep_cannot_be_read(tmp_path):
    from harness.analysis.load import load_results
    from harness.errors import ConfigError

    (tmp_path / "results.csv").write_text("cell_id,seed,status\na,0,ok\n")
    (tmp_path / "sweep.yaml").write_text("name: gone\nscene: {type: mesh, mesh: /nonexistent/part.ply}\n")
    with pytest.raises(ConfigError) as err:
        load_results(tmp_path)
    text = str(err.value)
    assert "/nonexistent/part.ply" in text and "has no grid.json" in text


def test_a_folder_without_its_grid_names_it_whatever_its_sweep_fails_on(tmp_path):
    """The hint does not depend on the parser's wording: an option this harness does not know
    fails the fallback as surely as a missing file."""
    from harness.analysis.load import load_results
    from harness.errors import ConfigError

    (tmp_path / "results.csv").write_text("cell_id,seed,status\na,0,ok\n")
    (tmp_path / "sweep.yaml").write_text("name: newer\nscene: {type: cuboid}\ncapture: {angle_step: 9, warp: 3}\n")
    with pytest.raises(ConfigError) as err:
        load_results(tmp_path)
    problems = err.value.problems
    assert any("warp" in p for p in problems) and problems[-1].endswith("a copied results folder should carry it")


def test_the_registry_reads_a_dense_column_as_its_sparse_twin():
    unit, text = describe("dense_pct_error_x1")
    assert unit == "%" and text.startswith("on the dense cloud: Eq. 6")
    assert describe("preprocess_1_clip_limit")[1].startswith("one column per swept key path")


@pytest.mark.parametrize("page, make", [("options.md", options_markdown), ("columns.md", columns_markdown),
                                        ("commands.md", commands_markdown)])
def test_the_committed_reference_pages_are_current(page, make):
    assert (ROOT / "docs" / "reference" / page).read_text() == make(), (
        "regenerate: .venv/bin/sphinx-build -b html docs docs/_build/html (or harness.cli.reference.write_reference)")


def test_every_command_is_in_the_commands_reference():
    text = commands_markdown()
    for command in ("sweep", "analyze", "plot", "advise", "study", "capture", "render", "measure", "targets",
                    "truth", "cache", "sweeps", "init", "schema"):
        assert f"## `harness {command}`" in text, command
