"""Warnings that repeat within one stage of a study, shown once with their count.

An estimator that is fitted several times per stage (a PCE per hyperbolic truncation, a
sequential Saltelli estimate per sample size, one evaluation per block) repeats the same
warning with other numbers. :func:`hold_warnings` keeps, inside a ``with`` block, the Python
warnings (``warnings.warn``) and the WARNING log records of the ``foldq.uq`` loggers;
:meth:`HeldWarnings.emit` shows each distinct warning (same logger or category and the same
text up to its numbers) once, with the number of repeats. :func:`summarised_warnings` does
both around one stage. Warning filters are left as they are (``error`` filters still raise).
"""

from __future__ import annotations

import contextlib
import logging
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

__all__ = ["HeldWarnings", "hold_warnings", "summarised_warnings"]

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _shape(text: str) -> str:
    """``text`` with every number replaced: repeats of one warning share their shape."""
    return _NUMBER.sub("#", text)


@dataclass
class HeldWarnings:
    """Log records and Python warnings held back by :func:`hold_warnings`."""

    records: list[logging.LogRecord] = field(default_factory=list)
    caught: list[warnings.WarningMessage] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.records) + len(self.caught)

    def groups(self) -> tuple[dict, dict]:
        """Records and warnings grouped by (logger or category, shape of the text)."""
        logs: dict[tuple, list] = {}
        for r in self.records:
            logs.setdefault((r.name, _shape(r.getMessage())), []).append(r)
        warns: dict[tuple, list] = {}
        for w in self.caught:
            warns.setdefault((w.category, _shape(str(w.message))), []).append(w)
        return logs, warns

    def emit(self, note: str = "", always: bool = False) -> int:
        """Show each distinct warning once (its first occurrence, with the repeat count and
        ``note``; ``note`` also on a single occurrence if ``always``); returns the number of
        distinct warnings shown."""
        logs, warns = self.groups()
        for recs in logs.values():
            rec = recs[0]
            msg = rec.getMessage() + _suffix(len(recs), note, always)
            rec.msg, rec.args = msg, None
            logging.getLogger(rec.name).handle(rec)
        for ws in warns.values():
            w = ws[0]
            warnings.warn_explicit(str(w.message) + _suffix(len(ws), note, always), w.category,
                                   w.filename, w.lineno)
        return len(logs) + len(warns)


def _suffix(n: int, note: str, always: bool = False) -> str:
    """`` (2 more like it during PCE 150 runs)`` for a repeated warning, else ``""`` (or
    `` (note)`` if ``always``)."""
    if n > 1:
        return f" ({n - 1} more like it{' ' + note if note else ''})"
    return f" ({note})" if always and note else ""


class _Hold(logging.Filter):
    def __init__(self, held: HeldWarnings):
        super().__init__()
        self.held = held

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno == logging.WARNING:
            self.held.records.append(record)
            return False
        return True


@contextlib.contextmanager
def hold_warnings(prefix: str = "foldq.uq") -> Iterator[HeldWarnings]:
    """Hold Python warnings and the WARNING records of the loggers under ``prefix``."""
    held = HeldWarnings()
    hold = _Hold(held)
    names = [n for n in list(logging.Logger.manager.loggerDict)
             if n == prefix or n.startswith(prefix + ".")]
    loggers = [logging.getLogger(n) for n in names]
    for lg in loggers:
        lg.addFilter(hold)
    try:
        with warnings.catch_warnings(record=True) as caught:
            try:
                yield held
            finally:
                held.caught.extend(caught)
    finally:
        for lg in loggers:
            lg.removeFilter(hold)


@contextlib.contextmanager
def summarised_warnings(stage: str, prefix: str = "foldq.uq") -> Iterator[HeldWarnings]:
    """Around one stage: each distinct warning shown once at its end (also when the stage
    raises), with its count."""
    held = HeldWarnings()
    try:
        with hold_warnings(prefix) as held:
            yield held
    finally:
        held.emit(f"during {stage}")
