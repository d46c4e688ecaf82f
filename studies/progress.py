"""One progress bar per study, with stage labels, an ETA and one line per stage.

A study creates ``StudyProgress(name, total)`` with the number of model evaluations it may
need, and wraps each stage in ``with bar.stage("Saltelli N=64..256", n):``. The bar is passed
to :func:`uq.evaluate` (its ``progress`` argument accepts any object with ``update``), so it
advances with every finished evaluation; evaluations served by the run store are counted at
the end of the stage. Each stage prints one line on stderr when it ends (what ran, how many
evaluations were computed, how many came from the store, how many failed, seconds). With
``enabled=False`` (``--quiet``) nothing is printed.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator

from tqdm.auto import tqdm

__all__ = ["StudyProgress"]


class StudyProgress:
    """Overall bar of one study (see the module docstring).

    Parameters
    ----------
    name : str
        Study name shown on the bar and the stage lines.
    total : int
        Expected model evaluations (an upper bound when a stage may stop early).
    enabled : bool
        False: no bar, no lines (``--quiet``).
    position : int
        Terminal line of the bar (1 for a study running beside another one's bar).
    """

    def __init__(self, name: str, total: int, enabled: bool = True, position: int = 0):
        self.name, self.enabled = name, enabled
        self.total = int(total)
        self._done = 0
        self._stage_done = 0
        self.lines: list[str] = []
        self._bar = tqdm(total=self.total, desc=name, unit="run", disable=not enabled,
                         file=sys.stderr, leave=False, dynamic_ncols=True,
                         position=position)

    def update(self, n: int = 1) -> None:
        """Advance by ``n`` computed evaluations (called by :func:`uq.evaluate`)."""
        self._stage_done += n
        self._done += n
        self._bar.update(n)

    @contextlib.contextmanager
    def stage(self, label: str, planned: int) -> Iterator[dict]:
        """Run one stage of ``planned`` evaluations; yields a dict to fill with counts.

        The caller may set ``info["from_store"]``, ``info["failed"]`` and ``info["runs"]``
        (evaluations used); the stage line reports them.
        """
        self.label(label)
        self._stage_done = 0
        info: dict = {"runs": planned, "from_store": 0, "failed": 0}
        t0 = time.perf_counter()
        yield info
        # evaluations that came from the store, or a stage that stopped before its plan
        rest = max(0, min(planned, info["runs"]) - self._stage_done)
        self._done += rest
        self._bar.update(rest)
        if info["runs"] < planned:  # stopped early: shrink the total, keep the ETA honest
            self.grow(info["runs"] - planned)
        seconds = time.perf_counter() - t0
        computed = self._stage_done
        parts = [f"{info['runs']} runs", f"{computed} computed"]
        if info["from_store"]:
            parts.append(f"{info['from_store']} from the run store")
        if info["failed"]:
            parts.append(f"{info['failed']} failed (expected: no equilibrium found; "
                         "dropped from the statistics)")
        line = f"{self.name}: {label}: {', '.join(parts)} ({seconds:.1f} s)"
        self.lines.append(line)
        if self.enabled:
            self._bar.write(line, file=sys.stderr)

    def grow(self, n: int) -> None:
        """Add ``n`` evaluations to the total (work queued as a study goes on; negative:
        planned work that will not be done)."""
        self.total += int(n)
        self._bar.total = self.total
        self._bar.refresh()

    def label(self, text: str) -> None:
        """Show ``text`` as the bar's current stage (outside a :meth:`stage` block)."""
        self._bar.set_description_str(f"{self.name}: {text}")

    def note(self, text: str) -> None:
        """One line on stderr (e.g. "reused from the cache")."""
        line = f"{self.name}: {text}"
        self.lines.append(line)
        if self.enabled:
            self._bar.write(line, file=sys.stderr)

    def close(self) -> None:
        self._bar.close()
