"""What the report runs (``ReportConfig``) and what it returns (``ReportResult``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from ..paths import default_out, default_store

__all__ = ["SECTIONS", "ReportConfig", "SectionStatus", "ReportResult", "ReportError"]

#: Report sections, in page order (names accepted by ``ReportConfig.sections`` / ``force``).
SECTIONS = ("paper", "uq", "discrepancy", "bench")


@dataclass(frozen=True)
class ReportConfig:
    """What the report runs and where it writes.

    Attributes
    ----------
    results : Path
        Output folder: ``report.html`` and the studies' sub-folders (``paper/``, ``uq/``,
        ``discrepancy/``, ``bench_model.json``); default ``./foldq-results``
        (``make report`` passes ``results``).
    sections : tuple of str
        Sections to run and show (a subset of :data:`SECTIONS`; page order is fixed).
    force : tuple of str
        Sections to recompute even when their cached result is valid (the UQ study always
        re-runs its analysis; its FE runs come from the run store).
    smoke : bool
        Every study at smoke size (tests; a few seconds each).
    store : Path or None
        Persistent run store of the UQ and discrepancy FE evaluations (default
        ``./.foldq-runs/foldq.sqlite``); the report cache sits beside it in
        ``report-cache/``. None: no store, no cache.
    parallel : bool
        Run the paper study in a separate process while the UQ and discrepancy studies run
        (the paper study is serial; the others use a process pool). The benchmark runs first,
        alone, so its timings are not disturbed.
    screenshot : bool
        Save a headless-Chromium screenshot of the page to ``results/report.png`` (skipped with
        a warning when no Chromium is found).
    quiet : bool
        No progress bars and no stage lines.
    """

    results: Path = field(default_factory=lambda: default_out(""))
    sections: tuple[str, ...] = SECTIONS
    force: tuple[str, ...] = ()
    smoke: bool = False
    store: Path | None = field(default_factory=default_store)
    parallel: bool = True
    screenshot: bool = True
    quiet: bool = False

    def __post_init__(self):
        for name in ("sections", "force"):
            value = getattr(self, name)
            if isinstance(value, str):
                raise ValueError(f"{name} must be a tuple of section names, got {value!r}")
            bad = [s for s in value if s not in SECTIONS]
            if bad:
                raise ValueError(f"{name}: unknown section(s) {bad}; allowed {list(SECTIONS)}")
        if not self.sections:
            raise ValueError("sections must name at least one section")

    @classmethod
    def smoke_size(cls, results: Path, **kw) -> ReportConfig:
        """Every study at smoke size into ``results`` (its own run store, no screenshot)."""
        results = Path(results)
        base = dict(results=results, smoke=True, store=results / ".runs" / "foldq.sqlite",
                    screenshot=False, quiet=True)
        return cls(**{**base, **kw})

    @property
    def cache_dir(self) -> Path | None:
        """The report cache: ``report-cache/`` beside the run store (None without a store)."""
        return None if self.store is None else Path(self.store).parent / "report-cache"


@dataclass(frozen=True)
class SectionStatus:
    """How one section was produced.

    Attributes
    ----------
    name : str
    cached : bool
        Result reused from the report cache (valid key) instead of re-running the study.
    seconds : float
        Wall time of the section (running or reading, rendering included).
    cache_key : str or None
    error : str or None
        ``"Type: message"`` when the section failed (the page shows it).
    """

    name: str
    cached: bool
    seconds: float
    cache_key: str | None = None
    error: str | None = None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ReportResult:
    """The written page and how each section was produced.

    Attributes
    ----------
    path : Path
        ``report.html``.
    sections : tuple of SectionStatus
    wall_s : float
    screenshot : Path or None
    provenance : dict
        The provenance block shown on the page.
    """

    path: Path
    sections: tuple[SectionStatus, ...]
    wall_s: float
    screenshot: Path | None
    provenance: dict = field(repr=False)

    def status(self, name: str) -> SectionStatus:
        """The :class:`SectionStatus` of section ``name``."""
        for s in self.sections:
            if s.name == name:
                return s
        raise KeyError(name)

    def to_dict(self) -> dict:
        return {"path": str(self.path), "wall_s": self.wall_s,
                "screenshot": None if self.screenshot is None else str(self.screenshot),
                "sections": [s.to_dict() for s in self.sections]}

    def __fspath__(self) -> str:
        return str(self.path)

    def __str__(self) -> str:
        return str(self.path)


class ReportError(RuntimeError):
    """Raised after the page is written when one or more sections failed."""

