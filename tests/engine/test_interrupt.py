"""Class 4 of the reliability issue: Ctrl-C (and SIGTERM) with --jobs N stops every child within a second or
two, records nothing for the stopped work, and a rerun resumes to the uninterrupted table."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pandas as pd
import pytest
from conftest import comparable_table

from harness.cli import main

pytestmark = pytest.mark.slow

SWEEP = textwrap.dedent("""
    name: interrupt
    scene: {type: cuboid, size_mm: [60, 40, 30]}
    capture: {angle_step: 15, resolution: [320, 240], spp: 4, noise: 0.005}
    preprocess:
      - {op: clahe, clip_limit: [0, 1.0, 2.0]}
    seeds: [0]
""")


def workers(results) -> list[int]:
    """Pids of harness task processes working for the results folder ``results``."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
        except OSError:
            continue
        if b"harness.engine.worker" in argv and str(results).encode() in argv:
            pids.append(int(entry))
    return pids


def stop_mid_sweep(sweep, out, cache, sig):
    """Start ``sweep`` with --jobs 2, send ``sig`` once its task processes work; return the
    exit status, its stderr, the seconds it took to exit and the workers it had when signalled."""
    cmd = [sys.executable, "-m", "harness.cli", "sweep", str(sweep), "--out", str(out), "--cache", str(cache),
           "--jobs", "2", "--no-progress"]
    # SIGINT's default restored in the child: a test runner started in the background by a shell
    # without job control inherits SIGINT ignored, and Python then never raises KeyboardInterrupt.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not workers(out) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert workers(out), "no task process started"
    time.sleep(1.0)  # let them get into real work (rendering)
    assert proc.poll() is None, "the sweep finished before it could be interrupted"
    busy = workers(out)
    t0 = time.monotonic()
    proc.send_signal(sig)
    out_text, err = proc.communicate(timeout=30)
    stopped_in = time.monotonic() - t0
    assert b"Traceback" not in err, f"workers when signalled: {busy}\n{out_text.decode()}\n{err.decode()}"
    assert stopped_in < 5, stopped_in
    time.sleep(2.0)
    assert workers(out) == []  # no child is still running two seconds later
    for record in out.rglob("record.json"):  # whatever finished is a real outcome, not a crash
        assert b'"crash"' not in record.read_bytes()
    return proc.returncode, err.decode()


def test_ctrl_c_then_sigterm_with_two_jobs_stop_the_children_and_the_rerun_resumes(tmp_path):
    """Ctrl-C (130) and then SIGTERM (143: what `kill`, a batch scheduler at its time limit and
    `docker stop` send, which by default would end the sweep at once and leave its children to
    the death signal, unannounced) each stop every child; the rerun gives the uninterrupted table."""
    sweep = tmp_path / "interrupt.yaml"
    sweep.write_text(SWEEP)
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "ref"), "--cache", str(tmp_path / "ref-cache"),
                 "--no-progress"]) == 0
    reference = comparable_table(tmp_path / "ref" / "results.csv")

    out, cache = tmp_path / "out", tmp_path / "cache"
    status, err = stop_mid_sweep(sweep, out, cache, signal.SIGINT)
    assert status == 130 and "interrupted" in err, (status, err)
    status, err = stop_mid_sweep(sweep, out, cache, signal.SIGTERM)  # resumed, then stopped again
    assert status == 143 and "terminated (SIGTERM)" in err and "rerun the same command" in err, (status, err)

    assert main(["sweep", str(sweep), "--out", str(out), "--cache", str(cache), "--jobs", "2", "--no-progress"]) == 0
    pd.testing.assert_frame_equal(comparable_table(out / "results.csv"), reference, check_exact=True)


def test_main_restores_the_sigterm_handler_it_replaced():
    before = signal.getsignal(signal.SIGTERM)
    assert main(["sweeps"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before
