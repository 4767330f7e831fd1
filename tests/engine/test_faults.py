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
from harness.store.integrity import verify_manifest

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
    """Flip one byte: in an archive, inside its largest array's data (a byte of a zip header's
    redundant copy of a checksum or size is ignored by every reader, so damaging it damages
    nothing); elsewhere at ``at`` of the file."""
    raw = bytearray(path.read_bytes())
    pos = int(len(raw) * at)
    if path.suffix == ".npz":
        import struct
        import zipfile

        with zipfile.ZipFile(path) as z:
            big = max(z.infolist(), key=lambda i: i.compress_size)
        name_len, extra_len = struct.unpack("<HH", raw[big.header_offset + 26:big.header_offset + 30])
        pos = big.header_offset + 30 + name_len + extra_len + big.compress_size // 2
    raw[pos] ^= 0xFF
    path.write_bytes(bytes(raw))


def truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 3])


def one(folder, pattern):
    return sorted(folder.rglob(pattern))[3 if "view" in pattern or "a0" in pattern else 0]


KINDS = {
    "render": lambda cache: one(cache / "renders", "a0*.npz"),
    "capture-image": lambda cache: one(cache / "captures", "view_*.png"),
    "capture-positions": lambda cache: one(cache / "captures", "positions/view_*.npz"),
    "ground-truth": lambda cache: next((cache / "captures").rglob("ground_truth.json")),
    "preprocessed": lambda cache: one(cache / "preprocessed", "view_*.png"),
    "features": lambda cache: one(cache / "features", "*.npz"),
    "matches": lambda cache: one(cache / "matches", "*.npz"),
}


def _damage(target, how):
    if how == "corrupt":
        flip(target)
    elif how == "truncate":
        truncate(target)
    else:
        target.unlink()


@pytest.mark.parametrize("how", ["corrupt", "truncate", "delete"])
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_a_damaged_cache_entry_is_recomputed_and_the_table_is_unchanged(copy, kind, how, caplog):
    sweep, out, cache, table = copy
    _damage(KINDS[kind](cache), how)
    if kind == "render":  # renders are read only to make a capture: make the capture needed
        shutil.rmtree(next((cache / "captures").iterdir()))
    record_of(out).unlink()
    assert rerun(sweep, out, cache) == 0
    pd.testing.assert_frame_equal(comparable_table(out / "results.csv"), table, check_exact=True)
    if how != "delete":
        assert "damaged" in caplog.text or "discarding" in caplog.text
    for folder in [*(cache / "captures").iterdir(), *(cache / "preprocessed").iterdir()]:
        assert verify_manifest(folder) == []  # healed


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_an_entry_deleted_while_the_cell_runs(copy, kind, monkeypatch):
    """Deleted after the cell checked its inputs, just before COLMAP starts: an entry read later
    (features, matches) is recomputed, one already read changes nothing, and one the cell reads
    again (images, labels, positions, ground truth) is found by the check after the cell and the
    cell reruns on the remade inputs."""
    import harness.engine.cell as sweep_module

    sweep, out, cache, table = copy
    real = sweep_module.reconstruct
    target = KINDS[kind](cache)
    calls = []

    def deleting(*a, **kw):
        if not calls:
            target.unlink()
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(sweep_module, "reconstruct", deleting)
    record_of(out).unlink()
    assert rerun(sweep, out, cache) == 0
    pd.testing.assert_frame_equal(comparable_table(out / "results.csv"), table, check_exact=True)
    in_a_manifest = kind.startswith("capture") or kind in ("ground-truth", "preprocessed")
    assert len(calls) == (2 if in_a_manifest else 1)  # rerun exactly when its inputs changed


def test_a_record_missing_keys_reruns_its_cell(copy, capsys):
    import json

    sweep, out, cache, table = copy
    record = record_of(out)
    data = json.loads(record.read_text())
    del data["status"]
    record.write_text(json.dumps(data))
    assert rerun(sweep, out, cache) == 0
    pd.testing.assert_frame_equal(comparable_table(out / "results.csv"), table, check_exact=True)


def test_an_input_that_keeps_changing_is_exit_1_and_records_nothing(copy, monkeypatch, capsys):
    """Something deletes a preprocessed image every time the cell runs: after two heals the
    sweep gives up with exit 1 rather than write a row from images it cannot trust."""
    import harness.engine.cell as sweep_module

    sweep, out, cache, _ = copy
    real = sweep_module.reconstruct

    def vanishing(image_dir, *a, **kw):
        sorted(image_dir.glob("*.png"))[5].unlink(missing_ok=True)
        return real(image_dir, *a, **kw)

    monkeypatch.setattr(sweep_module, "reconstruct", vanishing)
    record_of(out).unlink()
    assert rerun(sweep, out, cache) == 1
    err = capsys.readouterr().err
    assert "still damaged after being recomputed 2 times" in err and "Traceback" not in err
    assert not record_of(out).exists()


def test_a_fault_that_cannot_be_healed_is_exit_1_and_records_nothing(copy, monkeypatch, capsys):
    import harness.engine.cell as sweep_module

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


@pytest.mark.parametrize("jobs", ["1", "2"])  # in this process, and in task processes
def test_a_full_disk_is_exit_1_not_a_failed_row_and_the_rerun_heals(baseline, tmp_path, capsys, jobs):
    sweep, _, _, table = baseline
    disk = tmp_path / "disk"
    _mount_tmpfs(disk, "6m")  # the sweep needs about 25 MB: it fills up mid-stage
    try:
        code = rerun(sweep, disk / "out", disk / "cache", "--jobs", jobs)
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


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_results_disk_that_fills_mid_cell_resumes_to_the_clean_table(copy, tmp_path, jobs):
    """The cache on a roomy disk, the results on a small one: the cell's own database fills it.
    The run fails as a fault (with --jobs 1 COLMAP aborts the process itself when SQLite cannot
    write, so it runs as a command here); the rerun after space is freed starts the cell from a
    clean folder, not from the half-written database, and gives the clean run's table."""
    import sys

    sweep, _, cache, table = copy
    disk = tmp_path / "small"
    _mount_tmpfs(disk, "400k")
    try:
        argv = [sys.executable, "-m", "harness.cli", "sweep", str(sweep), "--out", str(disk / "out"),
                "--cache", str(cache), "--no-progress", "--jobs", jobs]
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=600)
        assert proc.returncode != 0 and proc.returncode != 2, proc.stderr
        if jobs == "2":  # the parent saw its cell's process die on a full disk: a fault, exit 1
            assert proc.returncode == 1 and "no space left" in proc.stderr.lower(), proc.stderr
        assert not list((disk / "out").rglob("record.json"))  # nothing recorded as the cell's outcome
        assert (disk / "out" / "cells").is_dir() and any((disk / "out" / "cells").rglob("database.db*"))
        subprocess.run(["mount", "-o", "remount,size=200m", str(disk)], check=True)
        assert rerun(sweep, disk / "out", cache) == 0
        pd.testing.assert_frame_equal(comparable_table(disk / "out" / "results.csv"), table, check_exact=True)
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_a_fault_reading_the_first_images_never_hides_the_mappings_failure(copy, monkeypatch, caplog):
    """The mapping fails and reading the first images' geometry then raises too: the cell is
    recorded failed for the mapping's own reason (and the fault is logged), not the reader's."""
    import harness.engine.cell as sweep_module
    from harness.pipeline.reconstruct import StageError

    sweep, out, cache, _ = copy
    real = sweep_module.reconstruct

    def failing(*a, **kw):
        real(*a, **kw)
        raise StageError("mapping", "no initial image pair found")

    def broken(*a, **kw):
        raise RuntimeError("database is locked")

    monkeypatch.setattr(sweep_module, "reconstruct", failing)
    monkeypatch.setattr(sweep_module, "first_images_geometry", broken)
    record_of(out).unlink()
    rerun(sweep, out, cache)
    row = pd.read_csv(out / "results.csv").iloc[0]
    assert (row["status"], row["failure_stage"]) == ("failed", "mapping")
    assert "no initial image pair found" in row["failure_reason"] and "locked" not in row["failure_reason"]
    assert row["first3_features"] > 0  # the database's statistics are still recorded
    assert "first images' statistics could not be read" in caplog.text
