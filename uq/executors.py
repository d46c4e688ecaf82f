"""One executor vocabulary for the CLI, TOML files, studies and the API.

An executor spec is one of

``"serial"``
    An in-process loop (no pickling; easiest to debug).
``"local"`` (or ``None``, or the older spelling ``"process"``)
    A process pool of ``os.cpu_count()`` workers on this machine.
``"local:<n>"``
    A process pool of ``n`` workers (``1 <= n <= 1024``).
``"dask:<address>"``
    A Dask ``distributed.Client`` connected to the scheduler at ``<address>``, written
    ``tcp://host:port``, ``tls://host:port`` (or ``host:port``, taken as ``tcp://``).
    Dask sends pickled frames and a plain ``tcp://`` scheduler has no authentication: only
    connect to a scheduler you trust (a warning says so once per process).
any object with ``submit(fn, *args)``
    A :class:`concurrent.futures.Executor` or a Dask client, used as given and never closed.

:func:`parse_executor` turns a spec into an :class:`ExecutorSpec` (raising ``ValueError``
naming the field for anything else) and :func:`open_executor` gives the object
:func:`uq.evaluate` submits to, closing what it opened.

The process pools made here (:func:`process_pool`) have workers that die with their parent:
on Linux each worker asks the kernel for ``SIGKILL`` when its parent exits
(``prctl(PR_SET_PDEATHSIG)``), and on every platform a daemon thread in each worker exits it
when its parent is gone, so a study killed by ``SIGKILL`` leaves no orphaned solver running.
:func:`terminate_pools` stops every live pool at once (used by signal handlers).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import logging
import os
import re
import signal
import sys
import threading
import time
import warnings
import weakref
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

logger = logging.getLogger(__name__)

__all__ = [
    "ExecutorSpec",
    "parse_executor",
    "check_dask_address",
    "open_executor",
    "process_pool",
    "terminate_pools",
    "SchedulerTrustWarning",
]

MAX_LOCAL_WORKERS = 1024
_DASK_SCHEMES = ("tcp", "tls", "ucx", "inproc")
_HOST = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.\-_]*[A-Za-z0-9])?)$")
_WORDS = "'serial', 'local', 'local:<n>', 'dask:<address>' or an Executor object"


class SchedulerTrustWarning(UserWarning):
    """Issued once per process when a Dask scheduler is used: it must be trusted."""


@dataclass(frozen=True)
class ExecutorSpec:
    """A parsed executor spec.

    Attributes
    ----------
    kind : str
        ``"serial"``, ``"local"``, ``"dask"`` or ``"object"``.
    workers : int or None
        Pool size of ``"local:<n>"`` (None: ``os.cpu_count()``).
    address : str or None
        Normalised scheduler address of ``"dask:..."`` (with its scheme).
    obj : object or None
        The executor object of kind ``"object"``.
    """

    kind: str
    workers: int | None = None
    address: str | None = None
    obj: Any = None

    def __str__(self) -> str:
        if self.kind == "local" and self.workers is not None:
            return f"local:{self.workers}"
        if self.kind == "dask":
            return f"dask:{self.address}"
        if self.kind == "object":
            return type(self.obj).__name__
        return self.kind

    @property
    def remote(self) -> bool:
        """True for a Dask scheduler (work leaves this process tree)."""
        return self.kind == "dask"


def check_dask_address(address: str, field: str = "executor") -> str:
    """Validate a Dask scheduler address; return it with an explicit scheme.

    Accepts ``scheme://host:port`` with scheme tcp, tls, ucx (port 1-65535), ``inproc://...``
    and ``host:port`` (taken as ``tcp://``). Raises ``ValueError`` naming ``field``.
    """
    text = address.strip()
    hint = "expected e.g. 'dask:tcp://127.0.0.1:8786' or 'dask:tls://scheduler.lan:8786'"
    if not text:
        raise ValueError(f"{field}: the dask executor needs a scheduler address; {hint}")
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    scheme = scheme.lower()
    if scheme not in _DASK_SCHEMES:
        raise ValueError(f"{field}: unknown dask address scheme {scheme!r} in {address!r}; "
                         f"allowed {list(_DASK_SCHEMES)}; {hint}")
    if scheme == "inproc":
        if not rest:
            raise ValueError(f"{field}: empty inproc address {address!r}; {hint}")
        return f"inproc://{rest}"
    host, colon, port = rest.rpartition(":")
    if not colon or not host:
        raise ValueError(f"{field}: dask address {address!r} has no port number; {hint}")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"{field}: dask address {address!r}: port must be an integer in "
                         f"1..65535, got {port!r}")
    if not _HOST.match(host):
        raise ValueError(f"{field}: dask address {address!r}: malformed host {host!r}; {hint}")
    return f"{scheme}://{host}:{int(port)}"


def parse_executor(value: Any, field: str = "executor") -> ExecutorSpec:
    """Parse an executor spec (see the module docstring).

    Parameters
    ----------
    value : None, str, ExecutorSpec or executor-like
    field : str
        Name used in error messages (``"--executor"``, ``"study.executor"``...).

    Raises
    ------
    ValueError
        One line naming ``field`` and the allowed forms.
    """
    if isinstance(value, ExecutorSpec):
        return value
    if value is None:
        return ExecutorSpec("local")
    if isinstance(value, str):
        text = value.strip()
        if text in ("serial", "local", "process"):
            return ExecutorSpec("serial" if text == "serial" else "local")
        if text.startswith("local:"):
            n = text[6:].strip()
            if not n.isdigit() or not 1 <= int(n) <= MAX_LOCAL_WORKERS:
                raise ValueError(f"{field}: 'local:<n>' needs a number of workers in "
                                 f"1..{MAX_LOCAL_WORKERS}, got {value!r}")
            return ExecutorSpec("local", workers=int(n))
        if text.startswith("dask:"):
            return ExecutorSpec("dask", address=check_dask_address(text[5:], field))
        raise ValueError(f"{field}: must be {_WORDS}, got {value!r}")
    if isinstance(value, bool) or not callable(getattr(value, "submit", None)):
        raise ValueError(f"{field}: must be {_WORDS} (an object with a submit(fn, *args) "
                         f"method), got {type(value).__name__}")
    return ExecutorSpec("object", obj=value)


_warned_trust = False


def warn_trust(address: str) -> None:
    """Warn (once per process) that the scheduler at ``address`` must be trusted."""
    global _warned_trust
    if _warned_trust:
        return
    _warned_trust = True
    plain = "" if address.startswith("tls://") else " and a tcp:// scheduler has no authentication"
    warnings.warn(f"dask scheduler {address}: work and results travel as pickled frames{plain}; "
                  "anyone who controls the scheduler can run code on this machine. Connect only "
                  "to a scheduler you trust (tls:// with certificates beyond your own network).",
                  SchedulerTrustWarning, stacklevel=3)


@contextlib.contextmanager
def open_executor(value: Any, field: str = "executor") -> Iterator[Any]:
    """The object :func:`uq.evaluate` submits to, for any executor spec; closed on exit.

    Yields ``"serial"``, a :func:`process_pool` (``"local"``), a ``distributed.Client``
    (``"dask:..."``) or the given object (never closed here).
    """
    spec = parse_executor(value, field)
    if spec.kind == "serial":
        yield "serial"
        return
    if spec.kind == "object":
        yield spec.obj
        return
    if spec.kind == "local":
        pool = process_pool(spec.workers)
        try:
            yield pool
        finally:
            shutdown_pool(pool)
        return
    try:
        import distributed
    except ImportError as exc:
        raise ValueError(f"{field}: 'dask:...' needs the dask extra "
                         "(pip install 'foldq[dask]')") from exc
    warn_trust(spec.address)
    try:
        client = distributed.Client(spec.address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        msg = " ".join(str(exc).split())
        raise ValueError(f"{field}: cannot connect to dask scheduler {spec.address}: "
                         f"{msg}") from exc
    try:
        yield client
    finally:
        client.close()


# ------------------------------------------------------------------ process pools
_POOLS: weakref.WeakSet[cf.ProcessPoolExecutor] = weakref.WeakSet()
_PR_SET_PDEATHSIG = 1


def _watch_parent(parent: int, interval: float) -> None:
    while True:
        time.sleep(interval)
        if os.getppid() != parent:
            os._exit(1)  # parent gone: do not finish work nobody will collect


#: Warnings filter action in pool workers (``"default"``; the foldq CLI sets ``"ignore"``
#: unless ``-v``, so a worker never prints a bare warning under a quiet parent).
WORKER_WARNINGS = "default"


def _worker_init(interval: float = 0.5, warning_action: str = "default") -> None:
    """Initializer of pool workers: die with the parent process.

    The parent is the process that started the worker (the study, or the forkserver that
    exits with it); a reparented worker (``getppid()`` changed) exits at once.
    """
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    # signals go to the parent, which stops the pool: workers ignore SIGINT from the tty and
    # die at once on SIGTERM (not the parent's handler inherited through fork)
    with contextlib.suppress(ValueError, OSError):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    warnings.simplefilter(warning_action)  # type: ignore[arg-type]
    if parent == 1 or os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent, interval), daemon=True,
                     name="foldq-parent-watch").start()


def process_pool(max_workers: int | None = None) -> cf.ProcessPoolExecutor:
    """A process pool whose workers die with this process (registered for :func:`terminate_pools`).

    Parameters
    ----------
    max_workers : int, optional
        Number of workers (default ``os.cpu_count()``).
    """
    n = max_workers or os.cpu_count() or 1
    pool = cf.ProcessPoolExecutor(max_workers=n, initializer=_worker_init,
                                  initargs=(0.5, WORKER_WARNINGS))
    _POOLS.add(pool)
    return pool


def _kill_workers(pool: cf.ProcessPoolExecutor) -> None:
    procs = dict(getattr(pool, "_processes", None) or {})
    for p in procs.values():
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.terminate()
    for p in procs.values():
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.join(timeout=5)
            if p.is_alive():
                p.kill()


def _join_manager(pool: cf.ProcessPoolExecutor, timeout: float = 5.0) -> None:
    """Wait for the pool's manager thread to close its wake-up pipe after a kill.

    On Python 3.11 the interpreter's exit hook wakes every manager thread unlocked; if the
    thread closes the pipe in between, the hook dies on a closed file descriptor and prints a
    traceback. Joining the thread here closes the pipe first, so the hook skips it.
    """
    thread = getattr(pool, "_executor_manager_thread", None)
    if thread is not None:
        with contextlib.suppress(RuntimeError):
            thread.join(timeout)


def shutdown_pool(pool: cf.ProcessPoolExecutor, interrupted: bool = False) -> None:
    """Shut ``pool`` down: wait for it normally, kill its workers when ``interrupted``."""
    if interrupted:
        # kill first, and leave the pending futures to the pool's manager thread (cancelling
        # them here races with it marking them broken: InvalidStateError on Python 3.11)
        _kill_workers(pool)
        pool.shutdown(wait=False, cancel_futures=False)
        _join_manager(pool)
    else:
        pool.shutdown(wait=True, cancel_futures=True)
    _POOLS.discard(pool)


def terminate_pools() -> int:
    """Kill the workers of every live pool made by :func:`process_pool`; return how many pools."""
    pools = list(_POOLS)
    for pool in pools:
        _kill_workers(pool)
        with contextlib.suppress(Exception):
            pool.shutdown(wait=False, cancel_futures=False)
        _join_manager(pool)
        _POOLS.discard(pool)
    return len(pools)
