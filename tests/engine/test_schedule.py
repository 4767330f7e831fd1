"""Parallel, resumable, crash-safe sweeps: one small sweep run serially is the reference that
2 jobs, a Dask cluster, the naive uncached pipeline and a run killed at random moments must
reproduce exactly (timings and paths aside)."""

import os
import random
import signal
import subprocess
import sys
import textwrap
import time

import pandas as pd
import pytest

from harness.cli import main
from harness.engine.schedule import Options, SweepBusy, run_sweep
from harness.store.cache import lock
from harness.store.layout import Layout
from harness.sweep.parser import load_sweep

pytestmark = pytest.mark.slow

SWEEP = textwrap.dedent("""
    name: sched
    scene: {type: cuboid, size_mm: [60, 40, 30]}
    capture: {angle_step: [15, 30], resolution: [320, 240], spp: 4, noise: 0.005}
    preprocess:
      - {op: clahe, clip_limit: [0, 2.0]}
    seeds: [0]
""")


def same(a, b) -> None:
    """Bit-identical numbers: renders, noise, SIFT, RANSAC and the mapper are all seeded."""
    pd.testing.assert_frame_equal(comparable(a), comparable(b), check_exact=True)


def comparable(table_file) -> pd.DataFrame:
    """The table without what legitimately differs between runs: timings, the folders it was
    written to, and how the work was split between processes."""
    df = pd.read_csv(table_file)
    drop = [c for c in df.columns if c.startswith("seconds_") or c in (
        "render_dir", "model_dir", "images_extracted", "pairs_matched")]
    return df.drop(columns=drop)


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    root = tmp_path_factory.mktemp("sched")
    path = root / "sched.yaml"
    path.write_text(SWEEP)
    return path


@pytest.fixture(scope="module")
def reference(sweep_file):
    root = sweep_file.parent
    layout = Layout(root / "serial", root / "serial-cache")
    t0 = time.perf_counter()
    outcome = run_sweep(load_sweep(sweep_file), layout, Options(progress=False))
    wall = time.perf_counter() - t0
    assert outcome.ran == 4
    t = outcome.table.set_index("capture_angle_step")
    assert (t.loc[15.0, "status"] == "ok").all()
    # At 30 degrees and 320 x 240 the mapper stops after a few views: lengths unmeasurable,
    # which is a failed row at stage measurement, of the scientific kind.
    thirty = t.loc[30.0]
    assert (thirty["status"] == "failed").all() and (thirty["failure_stage"] == "measurement").all()
    assert (thirty["failure_kind"] == "scientific").all() and (thirty["registered"] < thirty["n_views"]).all()
    return layout, wall


def test_rerun_of_a_finished_sweep_does_no_work(reference, sweep_file):
    layout, _ = reference
    before = layout.table.read_text()
    t0 = time.perf_counter()
    outcome = run_sweep(load_sweep(sweep_file), layout, Options(progress=False))
    assert outcome.ran == 0 and outcome.reused == 4
    assert time.perf_counter() - t0 < 5.0
    assert layout.table.read_text() == before


def test_coarser_angle_steps_reuse_features_and_matches(reference):
    layout, _ = reference
    df = pd.read_csv(layout.table).set_index(["capture_angle_step", "preprocess_0_clip_limit"])
    assert (df.loc[15.0, "images_extracted"] == 24).all()
    # 30-degree views are the even 15-degree views: nothing to extract, and their 30-degree
    # neighbour pairs were matched by the 15-degree cell (overlap 3 reaches 45 degrees).
    assert (df.loc[30.0, "images_extracted"] == 0).all()
    assert (df.loc[30.0, "pairs_matched"] == 24).all()  # 36 ring pairs, 12 of them cached


def test_two_jobs_give_the_same_table(reference, sweep_file):
    layout, _ = reference
    out = sweep_file.parent / "jobs2"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--cache", str(out) + "-cache",
                 "--jobs", "2", "--no-progress"]) == 0
    same(out / "results.csv", layout.table)


def test_naive_uncached_pipeline_gives_the_same_table(reference, sweep_file):
    layout, _ = reference
    out = Layout(sweep_file.parent / "naive", sweep_file.parent / "naive-cache")
    outcome = run_sweep(load_sweep(sweep_file), out, Options(progress=False, cache=False))
    assert (outcome.table["images_extracted"] == outcome.table["n_views"]).all()
    same(out.table, layout.table)


def test_dask_local_cluster_gives_the_same_table(reference, sweep_file):
    distributed = pytest.importorskip("distributed")
    layout, _ = reference
    out = sweep_file.parent / "dask"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert main(["sweep", str(sweep_file), "--out", str(out), "--cache", str(out) + "-cache",
                     "--backend", "dask", "--scheduler", cluster.scheduler_address, "--no-progress"]) == 0
    same(out / "results.csv", layout.table)


def first_row(proc: subprocess.Popen, table, timeout: float) -> None:
    """Wait until ``table`` holds a row (or the process ends, which fails the test)."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        assert proc.poll() is None, "the sweep finished before its first row could be seen"
        if table.exists() and len(pd.read_csv(table)) >= 1:
            return
        time.sleep(0.05)
    raise AssertionError(f"no row in {table} after {timeout:.0f} s")


def test_killed_at_random_moments_the_sweep_resumes_to_the_same_table(reference, sweep_file):
    """kill -9 the whole sweep (its process group) at random moments, mid-render, mid-cell,
    mid-write; each rerun must pick up what is missing and the final table must equal the
    uninterrupted one, with no row torn or repeated."""
    layout, wall = reference
    out, cache = sweep_file.parent / "killed", sweep_file.parent / "killed-cache"
    argv = [sys.executable, "-m", "harness.cli", "sweep", str(sweep_file), "--out", str(out),
            "--cache", str(cache), "--no-progress"]
    rng = random.Random(1234)
    kills = 0
    for attempt in range(5):
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        if attempt == 0:
            # The first kill lands just after the first row is written, with 3 of 4 cells to
            # go, however fast the machine runs now against the reference's wall time (a
            # random fraction of it let a less loaded run finish before any kill).
            first_row(proc, out / "results.csv", timeout=5 * wall)
            killed = True
        else:
            try:
                proc.wait(timeout=rng.uniform(0.5, 0.8 * wall))
                killed = False
            except subprocess.TimeoutExpired:
                killed = True
        if killed:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            kills += 1
        if (out / "results.csv").exists():
            partial = pd.read_csv(out / "results.csv")  # never torn: always parses
            assert partial["cell_id"].is_unique
        if proc.returncode == 0:
            break
    assert kills >= 1
    assert subprocess.run(argv, capture_output=True).returncode == 0
    same(out / "results.csv", layout.table)


def test_second_sweep_into_a_busy_folder_is_refused(reference, sweep_file, capsys):
    layout, _ = reference
    with lock(layout.results / ".lock"):
        with pytest.raises(SweepBusy):
            run_sweep(load_sweep(sweep_file), layout, Options(progress=False))
        assert main(["sweep", str(sweep_file), "--out", str(layout.results), "--cache", str(layout.cache),
                     "--no-progress"]) == 3
    assert "another `harness sweep`" in capsys.readouterr().err


def test_cell_timeout_is_a_failed_row_and_the_sweep_goes_on(reference, sweep_file, capsys):
    layout, _ = reference
    out = sweep_file.parent / "timeout"
    # The captures come from the reference's cache, so only the cells run against the clock.
    assert main(["sweep", str(sweep_file), "--out", str(out), "--cache", str(layout.cache),
                 "--cell-timeout", "0.5", "--no-progress"]) == 0
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 4 and (df["status"] == "failed").all()
    assert (df["failure_stage"] == "timeout").all()
    assert df["failure_reason"].str.contains("--cell-timeout 0.5 s").all()
    assert "failed: 4 at timeout" in capsys.readouterr().out
    # --retry-failed reruns exactly those cells.
    assert main(["sweep", str(sweep_file), "--out", str(out), "--cache", str(layout.cache),
                 "--retry-failed", "--no-progress"]) == 0
    same(out / "results.csv", layout.table)


def test_cache_info_and_clear(reference, tmp_path, capsys):
    layout, _ = reference
    assert main(["cache", "info", "--cache", str(layout.cache)]) == 0
    text = capsys.readouterr().out
    assert "features" in text and "matches" in text and "renders" in text
    from harness.store.layout import claim

    scratch = claim(tmp_path / "c", "cache")
    (scratch / "features" / "ab").mkdir(parents=True)
    (scratch / "features" / "ab" / "abc.npz").write_bytes(b"x" * 100)
    (scratch / "renders" / "k").mkdir(parents=True)
    assert main(["cache", "clear", "--cache", str(scratch), "--kind", "features"]) == 0
    assert not (scratch / "features").exists() and (scratch / "renders").exists()
    assert main(["cache", "clear", "--cache", str(scratch), "--kind", "bogus"]) == 2
