"""The ``harness`` command: :func:`main` parses the arguments (:mod:`harness.cli.parser`), runs
the command (:mod:`harness.cli.commands`) and turns what went wrong into an exit status (0
done, 2 bad input, 3 results folder busy, 1 a fault of the machine or of harness, 130
interrupted, 143 terminated); the statuses are explained in ``harness --help``."""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading

from harness.machine import pin_blas

# Before anything imports numpy or pycolmap: OpenBLAS reads its kernel choice once, when loaded.
pin_blas()

from harness.cli.commands import (  # noqa: E402 (after the pin)
    cmd_advise,
    cmd_analyze,
    cmd_cache,
    cmd_capture,
    cmd_init,
    cmd_measure,
    cmd_plot,
    cmd_render,
    cmd_schema,
    cmd_study,
    cmd_sweep,
    cmd_sweeps,
    cmd_targets,
    cmd_truth,
)
from harness.cli.evaluate import cmd_evaluate  # noqa: E402
from harness.cli.parser import build_parser, parse_args  # noqa: E402
from harness.errors import ConfigError, EnvironmentFault, Terminated  # noqa: E402

__all__ = ["COMMANDS", "build_parser", "main", "parse_args"]

COMMANDS = {"sweep": cmd_sweep, "render": cmd_render, "targets": cmd_targets, "measure": cmd_measure, "truth": cmd_truth,
            "plot": cmd_plot,
            "analyze": cmd_analyze, "advise": cmd_advise, "study": cmd_study, "evaluate": cmd_evaluate, "capture": cmd_capture,
            "cache": cmd_cache,
            "sweeps": cmd_sweeps, "init": cmd_init, "schema": cmd_schema}


def _terminate(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def _sigterm_stops():
    """While a command runs in the main thread, SIGTERM raises :class:`Terminated` there (the
    default would end the process at once: its children would be killed by the death signal
    without a word, the progress bar left half drawn); the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv=None) -> int:
    with _sigterm_stops():
        return _main(argv)


def _main(argv) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    from harness.engine.schedule import SweepBusy

    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return 2
    except SweepBusy as exc:
        print(exc, file=sys.stderr)
        return 3
    except BrokenPipeError:  # `harness sweep --dry-run | head`: the reader left, nothing is wrong
        sys.stdout = open(os.devnull, "w")
        return 0
    except KeyboardInterrupt as exc:
        what, status = ("terminated (SIGTERM)", 143) if isinstance(exc, Terminated) else ("interrupted", 130)
        print(f"harness: {what}; finished cells are saved, rerun the same command to resume", file=sys.stderr)
        return status
    except Exception as exc:
        if args.debug:
            raise
        if isinstance(exc, EnvironmentFault) or isinstance(exc, OSError):
            print(f"harness: {exc}\nnothing was recorded for the work that failed; fix the cause (free space, "
                  f"permissions) and rerun the same command to resume", file=sys.stderr)
        else:
            print(f"harness: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)",
                  file=sys.stderr)
        return 1

