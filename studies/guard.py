"""The ``foldq`` command's outer layer: exit statuses, one-line errors, signals, warnings.

:func:`run_command` runs one parsed command and turns every way it can end into an exit
status and at most one line on stderr:

====  ==================================================================================
0     success (a closed stdout pipe, ``foldq angle --json | head -c1``, ends quietly with
      141, the status of a process killed by SIGPIPE)
1     the computation failed (FE solve, a worker lost, store locked, disk full, out of memory)
2     bad input: command line, config file, data file, output folder, run store file,
      design sizes past their caps or past the cost threshold without ``--yes``
130   interrupted (SIGINT / Ctrl-C)
143   terminated (SIGTERM)
====  ==================================================================================

On SIGINT/SIGTERM the process pools are stopped and their workers killed; every finished
evaluation is already committed to the run store (one transaction per result), so rerunning
the same command resumes.

Python warnings (numpy/scipy numerical warnings) are captured while the command runs: with
``-v`` each is logged; otherwise one summary line is printed at the end of a successful run
(none under ``--quiet``, none after an error line); warnings inside pool workers are
shown only with ``-v``. Without ``-v``, log records of level
WARNING (e.g. "3 of 50 evaluations failed") are likewise held until the end: printed after a
success (not under ``--quiet``), dropped after an error, whose one line says what happened.
The one exception: the warning that a Dask scheduler must be trusted is printed when it
happens (unless ``--quiet``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any

log = logging.getLogger("foldq.cli")

__all__ = ["Terminated", "run_command", "signals", "captured_warnings", "error_status"]

EXIT_PIPE = 141
_RESUME = "finished evaluations are in the run store; rerun the same command to resume"


class Terminated(BaseException):
    """Raised in the main thread by the SIGTERM handler (not an ``Exception``: model code
    that catches ``Exception`` does not swallow it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"terminated by signal {signum}")
        self.signum = signum


@contextlib.contextmanager
def signals() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread while the block runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_term(signum: int, frame: Any) -> None:
        raise Terminated(signum)

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


class WarningLog:
    """Counts of the warnings seen, by category and first line of the message."""

    def __init__(self, verbose: bool, quiet: bool = False) -> None:
        self.verbose, self.quiet = verbose, quiet
        self.counts: Counter[tuple[str, str]] = Counter()

    def show(self, message: Any, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: Any = None) -> None:
        text = str(message).strip().splitlines()[0] if str(message).strip() else ""
        if category.__name__ == "SchedulerTrustWarning":  # a security notice: said at once
            if not self.quiet:
                print(f"warning: {text}", file=sys.stderr)
            return
        self.counts[(category.__name__, text[:100])] += 1
        if self.verbose:
            log.warning("%s: %s (%s:%d)", category.__name__, text, filename, lineno)

    def summary(self) -> str | None:
        if not self.counts:
            return None
        n = sum(self.counts.values())
        kinds = Counter()
        for (cat, _), c in self.counts.items():
            kinds[cat] += c
        (cat, text), _ = self.counts.most_common(1)[0]
        parts = ", ".join(f"{c} x {k}" for k, c in kinds.most_common())
        return (f"warning: {n} warning(s) during the run ({parts}); most frequent: {cat}: "
                f"{text}{'' if self.verbose else ' (each one with -v)'}")


@contextlib.contextmanager
def captured_warnings(verbose: bool, quiet: bool = False) -> Iterator[WarningLog]:
    """Collect every warning raised in this process while the block runs (the dask
    scheduler-trust warning is printed at once unless ``quiet``)."""
    wlog = WarningLog(verbose, quiet)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = wlog.show
        yield wlog


class _Deferred(logging.Handler):
    """Holds WARNING+ log records until the command has ended."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@contextlib.contextmanager
def deferred_logs(active: bool) -> Iterator[_Deferred | None]:
    """While the block runs, the root logger's WARNING+ records are held back (``active``);
    the caller replays them with :func:`replay` (after a success) or drops them (after an
    error: its one line says it all)."""
    if not active:
        yield None
        return
    root = logging.getLogger()
    saved = list(root.handlers)
    held = _Deferred()
    for h in saved:
        root.removeHandler(h)
    root.addHandler(held)
    try:
        yield held
    finally:
        root.removeHandler(held)
        for h in saved:
            root.addHandler(h)


def replay(held: _Deferred | None) -> None:
    """Pass the held records to the root logger's handlers (restored by then)."""
    if held is None:
        return
    root = logging.getLogger()
    for rec in held.records:
        for h in root.handlers:
            if rec.levelno >= h.level:
                h.handle(rec)


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


def error_status(err: BaseException) -> tuple[int, str]:
    """Exit status and the one stderr line for an exception that ended a command."""
    from foldq.model import FoldSolveError
    from foldq.uq import StoreError, StoreUnavailable
    from foldq.uq.evaluate import WorkerLost

    from .cli import BadInput
    from .config import ConfigError
    from .io import OutputError

    if isinstance(err, (BadInput, ConfigError, StoreError, OutputError)):
        return 2, f"error: {_one_line(err)}"
    if isinstance(err, RecursionError):
        return 2, ("error: input nested too deeply to read (RecursionError); a config file "
                   "or value with thousands of nested brackets is not a study")
    if isinstance(err, FoldSolveError):
        return 1, f"error: solve failed: {_one_line(err)}"
    if isinstance(err, (StoreUnavailable, WorkerLost)):
        return 1, f"error: {_one_line(err)}"
    if isinstance(err, MemoryError):
        return 1, (f"error: out of memory ({_one_line(err) or 'MemoryError'}); reduce the "
                   "design sizes or the number of workers")
    if isinstance(err, OSError):
        where = f" {err.filename}" if err.filename else ""
        return 1, f"error: cannot read or write{where}: {err.strerror or _one_line(err)}"
    return 1, f"error: {type(err).__name__}: {_one_line(err)}"


def _silence_stdout() -> None:
    """After a closed pipe: point stdout at /dev/null so the exit flush stays quiet."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _stop_pools() -> None:
    from foldq.uq.executors import terminate_pools

    with contextlib.suppress(Exception):
        terminate_pools()


def run_command(func: Callable[[Any], int | None], args: Any) -> int:
    """Run ``func(args)`` under :func:`signals` and :func:`captured_warnings`; exit status."""
    from foldq.uq import executors

    verbose = bool(getattr(args, "verbose", False))
    quiet = bool(getattr(args, "quiet", False))
    executors.WORKER_WARNINGS = "default" if verbose else "ignore"  # workers: -v shows them
    try:
        with signals(), deferred_logs(not verbose) as held, \
                captured_warnings(verbose, quiet) as wlog:
            status = int(func(args) or 0)
            with contextlib.suppress(BrokenPipeError):
                sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_PIPE
    except KeyboardInterrupt:
        _stop_pools()
        print(f"error: interrupted (SIGINT); {_RESUME}", file=sys.stderr)
        return 130
    except Terminated:
        _stop_pools()
        print(f"error: terminated (SIGTERM); {_RESUME}", file=sys.stderr)
        return 143
    except Exception as err:  # the CLI never shows a traceback
        _stop_pools()
        status, line = error_status(err)
        log.debug("command failed", exc_info=True)
        print(line, file=sys.stderr)
        return status
    if not quiet:  # the run's warnings (failed evaluations...), after its results
        replay(held)
    summary = wlog.summary()
    if summary is not None:
        if quiet:
            log.info("%s", summary)
        else:
            print(summary, file=sys.stderr)
    return status
