"""Class 2 of the reliability issue: harness writes into and deletes from its own folders only.

Every harness folder carries a marker (.harness.json); a command pointed at anything else (a
researcher's thesis folder, a file, another kind of harness folder, a read-only disk) stops
with exit 2 and a message, and every file there is as it was."""

import subprocess

import pytest
from conftest import TINY_SWEEP, snapshot

from harness.cli import main
from harness.store.layout import MARKER, claim, folder_kind


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY_SWEEP)
    return p


def test_cache_clear_refuses_a_folder_harness_did_not_make(user_folder, capsys):
    before = snapshot(user_folder)
    assert main(["cache", "clear", "--cache", str(user_folder)]) == 2
    assert main(["cache", "clear", "--cache", str(user_folder), "--kind", "features"]) == 2
    assert main(["cache", "info", "--cache", str(user_folder)]) == 2
    err = capsys.readouterr().err
    assert "not made by harness" in err and "nothing was changed" in err
    assert snapshot(user_folder) == before


def test_cache_clear_keeps_the_marker_and_other_kinds(tmp_path, capsys):
    cache = claim(tmp_path / "cache", "cache")
    for kind in ("features", "renders"):
        (cache / kind / "ab").mkdir(parents=True)
        (cache / kind / "ab" / "x.npz").write_bytes(b"x")
    assert main(["cache", "clear", "--cache", str(cache), "--kind", "features"]) == 0
    assert not (cache / "features").exists() and (cache / "renders" / "ab" / "x.npz").exists()
    assert folder_kind(cache) == "cache"


@pytest.mark.parametrize("flag", ["--out", "--cache"])
def test_sweep_refuses_to_write_into_a_users_folder(user_folder, sweep_file, tmp_path, flag, capsys):
    before = snapshot(user_folder)
    other = "--cache" if flag == "--out" else "--out"
    assert main(["sweep", str(sweep_file), flag, str(user_folder), other, str(tmp_path / "h"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(user_folder) in err and "not made by harness" in err and "Traceback" not in err
    assert snapshot(user_folder) == before  # results.csv and sweep.yaml untouched
    assert not (tmp_path / "h").exists()  # and the other folder was not made either


def test_out_naming_a_file_or_a_folder_of_another_kind(tmp_path, sweep_file, capsys):
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    assert main(["sweep", str(sweep_file), "--out", str(f), "--no-progress"]) == 2
    assert "is a file" in capsys.readouterr().err and f.read_text() == "mine"
    cache = claim(tmp_path / "cache", "cache")
    assert main(["sweep", str(sweep_file), "--out", str(cache), "--cache", str(tmp_path / "c2"), "--no-progress"]) == 2
    assert "holds a stage cache" in capsys.readouterr().err


def test_analyze_plot_and_advise_refuse_a_users_output_folder(user_folder, tmp_path, capsys):
    import cv2
    import numpy as np
    import pandas as pd

    results = claim(tmp_path / "res", "results")
    (results / "sweep.yaml").write_text("name: r\nscene: {type: cuboid}\npreprocess:\n  - {op: clahe, clip_limit: [0, 1]}\n")
    pd.DataFrame({"cell_id": ["0000-a", "0001-b"], "seed": [0, 0], "status": ["ok", "ok"],
                  "failure_stage": ["", ""], "failure_reason": ["", ""],
                  "preprocess_0_clip_limit": [0.0, 1.0], "mean_abs_pct_error": [0.2, 0.1],
                  "first3_pct_inliers": [90, 91], "first3_pct_matched": [30, 31],
                  "first3_features": [100, 110]}).to_csv(results / "results.csv", index=False)
    before = snapshot(user_folder)
    assert main(["analyze", str(results), "--out", str(user_folder)]) == 2
    assert main(["plot", str(results), "--out", str(user_folder)]) == 2
    photos = tmp_path / "photos"
    photos.mkdir()
    for i in range(3):
        cv2.imwrite(str(photos / f"IMG_{i:04d}.png"), np.full((40, 60, 3), 40 * i, np.uint8))
    assert main(["advise", str(photos), "--out", str(user_folder)]) == 2
    assert snapshot(user_folder) == before
    assert main(["analyze", str(results)]) == 0  # its own subfolders are made and marked
    assert folder_kind(results / "analysis") == "analysis"
    assert folder_kind(results / "analysis" / "figures") == "figures"


@pytest.mark.slow
def test_overwrite_deletes_only_what_harness_wrote(tmp_path, sweep_file, capsys):
    out, cache = tmp_path / "out", tmp_path / "cache"
    args = ["sweep", str(sweep_file), "--out", str(out), "--cache", str(cache), "--no-progress"]
    assert main(args) == 0
    (out / "my_notes.md").write_text("keep me")
    (out / "cells" / "my_plot.png").write_bytes(b"png")
    assert main(args + ["--overwrite"]) == 0
    assert (out / "my_notes.md").read_text() == "keep me" and (out / "cells" / "my_plot.png").exists()
    assert folder_kind(out) == "results" and folder_kind(cache) == "cache"
    assert (out / MARKER).exists()


def test_a_read_only_folder_is_a_message(tmp_path, sweep_file, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)], check=True,
                       capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        assert main(["sweep", str(sweep_file), "--out", str(ro / "out"), "--cache", str(tmp_path / "c"),
                     "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert "Read-only file system" in err and "Traceback" not in err
    finally:
        subprocess.run(["umount", "-l", str(ro)], capture_output=True)


def test_claim_accepts_new_empty_and_own_folders(tmp_path):
    assert claim(tmp_path / "a" / "b", "results") == tmp_path / "a" / "b"
    assert folder_kind(tmp_path / "a" / "b") == "results"
    claim(tmp_path / "a" / "b", "results")  # again: fine
    (tmp_path / "empty").mkdir()
    claim(tmp_path / "empty", "cache")
    assert folder_kind(tmp_path / "empty") == "cache"


def test_cache_info_and_clear_count_hard_linked_bytes_once(tmp_path, capsys):
    """A capture's images are hard links to its views: the same bytes, stored once. The total
    counts them once; clearing the captures alone frees only what no view still holds."""
    import os

    cache = claim(tmp_path / "cache", "cache")
    (cache / "views" / "v1").mkdir(parents=True)
    (cache / "views" / "v1" / "image.png").write_bytes(b"v" * 3000)
    (cache / "captures" / "c1" / "images").mkdir(parents=True)
    os.link(cache / "views" / "v1" / "image.png", cache / "captures" / "c1" / "images" / "view_000.png")
    (cache / "captures" / "c1" / "ground_truth.json").write_bytes(b"g" * 200)
    assert main(["cache", "info", "--cache", str(cache)]) == 0
    out = capsys.readouterr().out
    # captures 3200 bytes, views 3000, of which 3000 are the same file: 3200 on disk.
    assert f"{3200 / 2**20:10.1f} MiB on disk ({3000 / 2**20:.1f} MiB above are hard links" in out
    from harness.store.cache import clear, info

    rows = {r["kind"]: r for r in info(cache)}
    assert (rows["captures"]["bytes"], rows["captures"]["stored"]) == (3200, 3200)
    assert (rows["views"]["bytes"], rows["views"]["stored"]) == (3000, 0)
    assert clear(cache, ["captures"]) == 200  # the image stays in views/
    assert (cache / "views" / "v1" / "image.png").read_bytes() == b"v" * 3000
    assert clear(cache, ["views"]) == 3000
