"""Class 3 of the reliability issue: a fault in harness's own files or in the machine is never
a scientific result.

Each cache artifact kind is damaged (corrupted, truncated or deleted, before or during a run);
the rerun detects it, recomputes it and ends in the uninterrupted table. A fault that cannot be
healed, or a full disk, ends the sweep with exit 1 and records nothing for the cell, so the
next run retries it."""

import shutil
import subprocess

import pandas as pd
import pytest

from conftest import TINY_SWEEP, comparable_table
from harness.cli import main
from harness.integrity import verify_manifest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    sweep = root / "tiny.yaml"
    sweep.write_text(TINY_SWEEP)
    assert main(["sweep", str(sweep), "--out", str(root / "out"), "--cache", str(root / "cache"),
                 "--no-progress"]) == 0
    table = comparable_table(root / "out" / "results.csv")
    assert table["status"].tolist() == ["ok"]
    return sweep, root / "out", root / "cache", table


@pytest.fixture
def copy(baseline, tmp_path):
    """A private copy of the finished sweep's results and cache to damage."""
    sweep, out, cache, table = baseline
    shutil.copytree(out, tmp_path / "out")
    shutil.copytree(cache, tmp_path / "cache")
    return sweep, tmp_path / "out", tmp_path / "cache", table


def rerun(sweep, out, cache, *extra) -> int:
    return main(["sweep", str(sweep), "--out", str(out), "--cache", str(cache), "--no-progress", *extra])


def record_of(out):
    (cell,) = (out / "cells").iterdir()
    return cell / "record.json"


def flip(path, at=0.5):
    raw = bytearray(path.read_bytes())
    raw[int(len(raw) * at)] ^= 0xFF
    path.write_bytes(bytes(raw))


def truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 3])


def one(folder, pattern):
    return sorted(folder.rglob(pattern))[3 if "view" in pattern or "a0" in pattern else 0]


@pytest.mark.parametrize("kind, damage", [
    ("render", truncate), ("capture-image", flip), ("capture-positions", truncate),
    ("preprocessed", "delete"), ("features", truncate), ("matches", flip), ("ground-truth", flip),
])
def test_a_damaged_cache_entry_is_recomputed_and_the_table_is_unchanged(copy, kind, damage, caplog):
    sweep, out, cache, table = copy
    target = {
        "render": lambda: one(cache / "renders", "a0*.npz"),
        "capture-image": lambda: one(cache / "captures", "view_*.png"),
        "capture-positions": lambda: one(cache / "captures", "positions/view_*.npz"),
        "preprocessed": lambda: one(cache / "preprocessed", "view_*.png"),
        "features": lambda: one(cache / "features", "*.npz"),
        "matches": lambda: one(cache / "matches", "*.npz"),
        "ground-truth": lambda: next((cache / "captures").rglob("ground_truth.json")),
    }[kind]()
    if damage == "delete":
        target.unlink()
    else:
        damage(target)
    if kind == "render":  # renders are read only to make a capture: make the capture needed
        shutil.rmtree(next((cache / "captures").iterdir()))
    record_of(out).unlink()
    assert rerun(sweep, out, cache) == 0
    pd.testing.assert_frame_equal(comparable_table(out / "results.csv"), table, check_exact=True)
    assert any(w in caplog.text for w in ("damaged", "discarding")) or damage == "delete"
    for folder in [*(cache / "captures").iterdir(), *(cache / "preprocessed").iterdir()]:
        assert verify_manifest(folder) == []  # healed


def test_an_input_deleted_while_the_cell_runs_is_recomputed(copy, monkeypatch, caplog):
    """A preprocessed image disappears between its check and COLMAP reading it."""
    import harness.sweep as sweep_module

    sweep, out, cache, table = copy
    real = sweep_module.reconstruct
    calls = []

    def vanishing(image_dir, *a, **kw):
        if not calls:
            sorted(image_dir.glob("*.png"))[5].unlink()
        calls.append(1)
        return real(image_dir, *a, **kw)

    monkeypatch.setattr(sweep_module, "reconstruct", vanishing)
    record_of(out).unlink()
    assert rerun(sweep, out, cache) == 0
    assert len(calls) == 2  # the cell ran again after the set was remade
    assert "damaged input" in caplog.text
    pd.testing.assert_frame_equal(comparable_table(out / "results.csv"), table, check_exact=True)


def test_a_record_missing_keys_reruns_its_cell(copy, capsys):
    import json

    sweep, out, cache, table = copy
    record = record_of(out)
    data = json.loads(record.read_text())
    del data["status"]
    record.write_text(json.dumps(data))
    assert rerun(sweep, out, cache) == 0
    pd.testing.assert_frame_equal(comparable_table(out / "results.csv"), table, check_exact=True)


def test_a_fault_that_cannot_be_healed_is_exit_1_and_records_nothing(copy, monkeypatch, capsys):
    import harness.sweep as sweep_module

    sweep, out, cache, _ = copy

    def failing(*a, **kw):
        raise RuntimeError("the image reader returned garbage")

    monkeypatch.setattr(sweep_module, "reconstruct", failing)
    monkeypatch.setattr(sweep_module, "_damaged", lambda *f: [f"{cache}/x.png: checksum mismatch"])
    record_of(out).unlink()
    assert rerun(sweep, out, cache) == 1
    err = capsys.readouterr().err
    assert "still damaged" in err and "Traceback" not in err and "rerun" in err
    assert not record_of(out).exists()  # not a scientific row: the next run retries the cell


def _mount_tmpfs(path, size):
    path.mkdir(parents=True, exist_ok=True)
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], check=True,
                       capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("cannot mount a tmpfs here (needs root and mount rights)")


def test_a_full_disk_is_exit_1_not_a_failed_row_and_the_rerun_heals(baseline, tmp_path, capsys):
    sweep, _, _, table = baseline
    disk = tmp_path / "disk"
    _mount_tmpfs(disk, "6m")  # the sweep needs about 25 MB: it fills up mid-stage
    try:
        code = rerun(sweep, disk / "out", disk / "cache")
        err = capsys.readouterr().err
        assert code == 1, err
        assert "No space left" in err or "disk" in err
        assert "Traceback" not in err
        records = list((disk / "out").rglob("record.json"))
        assert not records  # nothing recorded as the cell's outcome
        subprocess.run(["mount", "-o", "remount,size=200m", str(disk)], check=True)
        assert rerun(sweep, disk / "out", disk / "cache") == 0
        pd.testing.assert_frame_equal(comparable_table(disk / "out" / "results.csv"), table, check_exact=True)
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)
