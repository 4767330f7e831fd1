"""Scheduling a sweep: which work is left, where it runs, and the table written as it lands.

A sweep runs in two phases. First every capture that a pending cell needs (Mitsuba renders and
the sensor model), with the renders split by angle across the workers; then the cells. Cells
whose ``record.json`` matches their configuration are done and are not scheduled again, so an
interrupted sweep (Ctrl-C, kill -9) resumes with only the missing work, and a finished one
reruns in the time it takes to read its records.

Backends:

* ``local`` with ``jobs=1`` and no timeout: in this process, one task after another;
* ``local`` with ``jobs > 1`` or a ``cell_timeout``: every task in its own child process
  (``python -m harness.engine.worker``), at most ``jobs`` at a time. A child that overruns the timeout
  is killed and its cell recorded as failed at stage ``timeout``; a child that dies (a native
  abort in COLMAP, the OOM killer) is recorded as failed at stage ``crash``, and the sweep
  goes on. (joblib's pools cannot do either: one lost worker aborts the whole ``Parallel``
  call and its timeout is not per task; so the pool here is threads waiting on processes.)
* ``dask``: the same child-process tasks, submitted to an existing ``distributed`` cluster.
  Workers and driver must see the results and cache folders at the same paths (a shared
  file system); workers return the records and the driver writes the table.

Only the driver writes ``results.csv``, atomically, after every finished cell, in cell order.
A lock on the results folder refuses a second sweep into it while one runs.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from harness.engine import processes
from harness.errors import ConfigError, EnvironmentFault, Status, full_disk
from harness.render.capture import capture_key, is_rendered, render_key, view_angles
from harness.store.integrity import is_complete
from harness.store.layout import Layout, atomic_write_text, render_file
from harness.sweep.grid import Sweep

#: A cell's own timeout stage and reason, as they appear in the table.
TIMEOUT_STAGE, CRASH_STAGE = "timeout", "crash"


class SweepBusy(RuntimeError):
    """Another sweep holds the results folder's lock."""


@dataclass(frozen=True)
class Task:
    """One unit of work: render some angles, make one capture, or run one cell."""

    kind: str  # "render" | "capture" | "cell"
    index: int  # the cell (by position in the sweep) whose options define the work
    angles: tuple[float, ...] = ()

    @property
    def name(self) -> str:
        from harness.options import stable_hash

        return f"{self.kind}-{self.index:04d}" + (f"-{stable_hash(list(self.angles), 8)}" if self.angles else "")

    def argv(self, layout: Layout) -> list[str]:
        a = [sys.executable, "-m", "harness.engine.worker", str(layout.results), str(layout.cache), self.kind,
             str(self.index)]
        return a + [repr(x) for x in self.angles]


@dataclass
class Options:
    """How to run a sweep (command-line flags of ``harness sweep``)."""

    jobs: int = 1
    backend: str = "local"  # local | dask
    scheduler: str | None = None  # dask scheduler address, tcp://host:port
    cell_timeout: float | None = None  # seconds
    overwrite: bool = False
    retry_failed: bool = False
    progress: bool = True
    cache: bool = True  # False: recompute features and matches (the naive pipeline, for benchmarks)

    def __post_init__(self):
        """Every problem with the options at once (ConfigError), from the command line or Python."""
        problems = []
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            problems.append(f"--jobs {self.jobs}: expected an integer >= 1")
        if self.cell_timeout is not None and not (math.isfinite(self.cell_timeout) and self.cell_timeout > 0):
            problems.append(f"--cell-timeout {self.cell_timeout}: expected seconds > 0")
        if self.backend not in ("local", "dask"):
            problems.append(f"--backend {self.backend!r}: expected 'local' or 'dask'")
        if self.backend == "dask" and not self.scheduler:
            problems.append("--backend dask needs --scheduler tcp://HOST:PORT")
        if problems:
            raise ConfigError(problems)


@dataclass
class Outcome:
    """What a sweep run did."""

    table: pd.DataFrame
    ran: int = 0  # cells computed in this run
    reused: int = 0  # cells whose records were already there
    seconds: float = 0.0
    task_seconds: dict[str, float] = field(default_factory=dict)  # per task kind, summed


def run_task(task: Task, sweep: Sweep, layout: Layout, cache: bool = True) -> dict:
    """Do one task in this process; return the cell's row (cell tasks) or a timing record."""
    from harness.engine.cell import run_cell
    from harness.render.capture import make_capture, render_views

    c = sweep.cells[task.index].config
    t0 = time.perf_counter()
    if task.kind == "render":
        render_views(layout, c.scene, c.capture, list(task.angles))
    elif task.kind == "capture":
        make_capture(layout, c.scene, c.capture, c.seed)
    elif task.kind == "cell":
        return run_cell(sweep.cells[task.index], layout, cache=cache)
    else:
        raise ValueError(f"unknown task kind {task.kind!r}")
    out = {"kind": task.kind, "seconds": time.perf_counter() - t0}
    if task.kind == "render":  # what `sweep --dry-run` estimates the next sweep's renders from
        from harness.engine.estimate import render_record

        out.update(render_record(c, len(task.angles)))
    # The task's log, in a worker process or this one: a worker's parent reads its seconds back.
    (layout.results / "logs").mkdir(parents=True, exist_ok=True)
    atomic_write_text(layout.results / "logs" / f"{task.name}.json", json.dumps(out))
    return out


class _Children:
    """The task processes this process started and still waits on, so an interrupt can stop
    them all at once (they run in their own sessions, out of reach of the terminal's Ctrl-C)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._procs: set[subprocess.Popen] = set()
        self.stopping = threading.Event()

    def add(self, proc: subprocess.Popen) -> None:
        with self._lock:
            self._procs.add(proc)
        if self.stopping.is_set():  # started just as the sweep was being stopped
            self.stop_all()

    def discard(self, proc: subprocess.Popen) -> None:
        with self._lock:
            self._procs.discard(proc)

    def stop_all(self, grace: float = 1.0) -> None:
        """SIGTERM every child's process group, then SIGKILL what is left after ``grace`` s."""
        self.stopping.set()
        with self._lock:
            procs = list(self._procs)
        for sig in processes.STOP_SIGNALS:
            for proc in procs:
                if proc.poll() is None:
                    processes.kill(proc, sig)
            deadline = time.monotonic() + grace
            while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
                time.sleep(0.02)


CHILDREN = _Children()


class _Stopped(Exception):
    """A task whose process was stopped by an interrupt: it has no outcome to record."""


def _fault_message(log: Path) -> str:
    from harness.errors import FAULT_PREFIX

    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        lines = []
    found = [ln[len(FAULT_PREFIX):] for ln in lines if ln.startswith(FAULT_PREFIX)]
    return found[-1] if found else f"environment fault (see {log})"


def run_isolated(task: Task, cell, layout: Layout, timeout: float | None, cache: bool = True) -> dict:
    """Run ``task`` (for ``cell``, the sweep's cell it names) in a child process; return what
    it returned, or a failure row for the cell.

    Used by the process pool and on Dask workers (where it runs on the worker's machine).
    """
    from harness.engine.cell import saved_record, write_record
    from harness.render.variant import choose_variant

    variant = choose_variant()  # probed once here (it may set DRJIT_LIBLLVM_PATH), not per child
    env = dict(os.environ)
    env["HARNESS_MITSUBA_VARIANT"] = variant
    if not cache:
        env["HARNESS_NO_STAGE_CACHE"] = "1"
    log = layout.results / "logs" / f"{task.name}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if CHILDREN.stopping.is_set():
        raise _Stopped(task.name)
    proc = _run_child(task.argv(layout), env, log, timeout)
    seconds = time.perf_counter() - t0
    if CHILDREN.stopping.is_set() and proc.returncode != 0:
        raise _Stopped(task.name)  # killed by the interrupt: neither a crash nor a result
    from harness.errors import FAULT_EXIT

    if proc.returncode == FAULT_EXIT:
        raise EnvironmentFault(_fault_message(log))
    result_file = layout.results / "logs" / f"{task.name}.json"
    if task.kind != "cell":
        if proc.returncode != 0:
            raise RuntimeError(f"{task.kind} task for cell {task.index} failed (exit {proc.returncode}); "
                               f"see {log}")
        return {"kind": task.kind, "seconds": json.loads(result_file.read_text())["seconds"]}
    done = saved_record(cell, layout)
    if done is not None:
        return done
    return write_record(cell, layout, _failure(cell, layout, proc.returncode, seconds, timeout, log))


def _run_child(argv: list[str], env: dict, log: Path, timeout: float | None) -> subprocess.Popen:
    """Run one child in its own session, its output appended to ``log``; killed (its whole
    process group) when it overruns ``timeout`` or this process is interrupted."""
    with open(log, "ab") as out:
        proc = processes.spawn(argv, env, out)
        CHILDREN.add(proc)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            processes.kill(proc)
            proc.wait()
        except BaseException:
            processes.kill(proc)
            proc.wait()
            raise
        finally:
            CHILDREN.discard(proc)
    return proc


def _failure(cell, layout: Layout, returncode: int, seconds: float, timeout: float | None, log: Path) -> dict:
    """The failure row of a cell whose child left no record: a timeout or a crash (a death with
    the disk full is the machine's fault, not the cell's: EnvironmentFault)."""
    from harness.engine.cell import failed_row

    full = full_disk(layout.cell_dir(cell.cell_id), layout.cache)
    if returncode != 0 and full is not None:  # COLMAP aborts when SQLite cannot write: the disk's fault
        raise EnvironmentFault(f"cell {cell.cell_id}: its process died (exit {returncode}) with no space left "
                               f"on the disk of {full}; nothing was recorded for it")
    if processes.killed(returncode) and timeout is not None and seconds >= timeout:
        stage, reason = TIMEOUT_STAGE, f"--cell-timeout {timeout:g} s exceeded"
    elif processes.died_of_signal(returncode) is not None:
        stage, reason = CRASH_STAGE, f"the cell's process died of signal {-returncode} ({log.name})"
    else:
        stage, reason = CRASH_STAGE, f"the cell's process exited {returncode} without a record ({log.name})"
    return failed_row(cell, stage, reason, seconds)


def pending(sweep: Sweep, layout: Layout) -> tuple[list[int], dict[int, dict]]:
    """Cells still to run, and the saved rows of those already done."""
    from harness.engine.cell import saved_record

    todo, done = [], {}
    for i, cell in enumerate(sweep.cells):
        row = saved_record(cell, layout)
        if row is None:
            todo.append(i)
        else:
            done[i] = row
    return todo, done


def capture_tasks(sweep: Sweep, todo: list[int], layout: Layout, jobs: int) -> tuple[list[Task], list[Task]]:
    """Render tasks (missing angles split across ``jobs``) and capture tasks the cells need."""
    captures: dict[str, int] = {}
    angles: dict[str, tuple[int, set]] = {}
    for i in todo:
        c = sweep.cells[i].config
        key = capture_key(c.scene, c.capture, c.seed)
        if key in captures or is_complete(layout.capture_dir(key)):
            continue
        captures[key] = i
        if not is_rendered(c.scene):
            continue
        rkey = render_key(c.scene, c.capture)
        folder = layout.render_dir(rkey)
        missing = {a for a in view_angles(c.capture) if not render_file(folder, a, ".npz").exists()}
        first, have = angles.get(rkey, (i, set()))
        angles[rkey] = (first, have | missing)
    renders = []
    for i, needed in angles.values():
        needed = sorted(needed)
        k = max(1, min(jobs, len(needed)))
        for part in range(k):
            chunk = tuple(needed[part::k])
            if chunk:
                renders.append(Task("render", i, chunk))
    return renders, [Task("capture", i) for i in captures.values()]


class _Runner:
    """Runs batches of tasks on the chosen backend and reports each as it finishes."""

    def __init__(self, sweep: Sweep, layout: Layout, opts: Options):
        self.sweep, self.layout, self.opts = sweep, layout, opts
        self.isolated = opts.backend == "dask" or opts.jobs > 1 or opts.cell_timeout is not None
        self.client = None
        if opts.backend == "dask":
            try:
                from distributed import Client
            except ImportError:
                raise ConfigError(["--backend dask needs the 'distributed' package: "
                                   "pip install 'harness[dask]'"]) from None
            self.client = Client(opts.scheduler)

    def close(self):
        if self.client is not None:
            self.client.close()

    def run(self, tasks: list[Task], on_done) -> None:
        if not tasks:
            return
        timeout = lambda t: self.opts.cell_timeout if t.kind == "cell" else None  # noqa: E731
        if not self.isolated:
            for t in tasks:
                on_done(t, run_task(t, self.sweep, self.layout, cache=self.opts.cache))
            return
        if self.client is not None:
            from distributed import as_completed

            futures = {self.client.submit(run_isolated, t, self.sweep.cells[t.index], self.layout, timeout(t),
                                          self.opts.cache,
                                          pure=False, key=f"harness-{self.sweep.name}-{t.name}-{time.time_ns()}"): t
                       for t in tasks}
            try:
                for fut in as_completed(futures):
                    on_done(futures[fut], fut.result())
            except BaseException:
                self.client.cancel(list(futures))
                raise
            return
        pool = ThreadPoolExecutor(max_workers=self.opts.jobs)
        futures = {pool.submit(run_isolated, t, self.sweep.cells[t.index], self.layout, timeout(t),
                               self.opts.cache): t for t in tasks}
        try:
            while futures:
                finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                for fut in finished:
                    on_done(futures.pop(fut), fut.result())
        except BaseException:
            # Ctrl-C, or a fault that makes the rest pointless: stop every child now. Finished
            # cells are already recorded; the stopped ones record nothing and rerun next time.
            CHILDREN.stop_all()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        finally:
            pool.shutdown(wait=True)
            CHILDREN.stopping.clear()


def _clear(sweep: Sweep, layout: Layout, failed_only: bool) -> None:
    from harness.engine.cell import saved_record

    for cell in sweep.cells:
        record = layout.cell_dir(cell.cell_id) / "record.json"
        if not record.exists():
            continue
        row = saved_record(cell, layout)
        if not failed_only or (row is not None and row.get("status") != Status.OK):
            record.unlink()
    if not failed_only:
        layout.table.unlink(missing_ok=True)


def run_sweep(sweep: Sweep, layout: Layout, opts: Options | None = None, only=None, **kw) -> Outcome:
    """Run (or resume) every cell of ``sweep`` (or only those whose indices are in ``only``: a
    search's next batch; the table holds every cell run so far); return and save the table.

    Raises :class:`ConfigError` for a different configuration already in the folder (unless
    ``overwrite``) and :class:`SweepBusy` while another sweep writes into it.
    """
    from tqdm import tqdm

    from harness.engine.results import prepare, write_table
    from harness.store.cache import LockHeld, lock
    from harness.store.layout import claim

    opts = opts or Options(**kw)
    for folder, kind in ((layout.results, "results"), (layout.cache, "cache")):
        claim(folder, kind, create=False)  # both checked before either is made
    claim(layout.results, "results")
    claim(layout.cache, "cache")
    t_start = time.perf_counter()
    try:
        with lock(layout.results / ".lock", blocking=False):
            prepare(sweep, layout, opts.overwrite)
            if opts.overwrite or opts.retry_failed:
                _clear(sweep, layout, failed_only=not opts.overwrite)
            todo, done = pending(sweep, layout)
            todo = [i for i in todo if only is None or i in only]  # a search's batch
            outcome = Outcome(table=pd.DataFrame(), reused=len(done))
            rows = dict(done)
            runner = _Runner(sweep, layout, opts)
            try:
                renders, captures = capture_tasks(sweep, todo, layout, opts.jobs)

                def timed(task, result):
                    outcome.task_seconds[task.kind] = outcome.task_seconds.get(task.kind, 0.0) + result["seconds"]

                runner.run(renders, timed)
                runner.run(captures, timed)
                bar = tqdm(total=len(sweep.cells) if only is None else len(done) + len(todo), initial=len(done),
                           desc=sweep.name, unit="cell", disable=not opts.progress)

                def landed(task, row):
                    rows[task.index] = row
                    outcome.ran += 1
                    outcome.task_seconds["cell"] = outcome.task_seconds.get("cell", 0.0) + (row.get("seconds_cell") or 0)
                    write_table([rows[i] for i in sorted(rows)], layout)
                    bar.set_postfix_str(progress_note(row, [rows[i] for i in sorted(rows)]))
                    bar.update()

                runner.run([Task("cell", i) for i in todo], landed)
                bar.close()
            finally:
                runner.close()
            write_table([rows[i] for i in sorted(rows)], layout)
            outcome.table = pd.DataFrame([rows[i] for i in sorted(rows)])
            outcome.seconds = time.perf_counter() - t_start
            return outcome
    except LockHeld as held:
        raise SweepBusy(f"{layout.results}: another `harness sweep` (pid {held.owner}) is writing into this "
                        f"folder; wait for it, or use --out elsewhere") from None


def progress_note(row: dict, rows: list[dict]) -> str:
    """The progress line's note after a cell lands: the counts so far and the last cell's outcome,
    its mean |%E| where it measured and its failure stage where it failed (never "nan%")."""
    ok = sum(r.get("status") == Status.OK for r in rows)
    counts = f"{ok} ok, {len(rows) - ok} failed"
    if row.get("status") != Status.OK:
        return f"{counts}; last failed at {row.get('failure_stage') or 'an unknown stage'}"
    for column, where in (("mean_abs_pct_error", ""), ("dense_mean_abs_pct_error", " (dense)")):
        err = row.get(column)  # the printed cuboid's faces have no sparse points: its dense cloud's
        if isinstance(err, (int, float)) and math.isfinite(err):
            return f"{counts}; last mean |%E| {err:.2f} %{where}"
    return f"{counts}; last ok (no length measured)"


def summary(outcome: Outcome) -> str:
    """One line per status and failure stage, as the sweep prints at its end."""
    t = outcome.table
    ok = int((t["status"] == Status.OK).sum()) if len(t) else 0
    parts = [f"{ok}/{len(t)} cells ok"]
    if len(t) and ok < len(t):
        by = t[t["status"] != Status.OK].groupby("failure_stage").size()
        parts.append("failed: " + ", ".join(f"{n} at {stage}" for stage, n in by.items()))
    parts.append(f"{outcome.ran} run now, {outcome.reused} reused, {outcome.seconds:.1f} s")
    return "; ".join(parts)
