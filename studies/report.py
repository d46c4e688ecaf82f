"""``make report`` / ``foldq report``: run the studies and write ``results/report.html``.

The page is self-contained (figures embedded as base64 PNG, no external resources) and has,
in order: the reproduction of Zhao et al. 2022 (:mod:`studies.paper`), the fold-angle
uncertainty study (:mod:`studies.uq_fold`: band vs thickness, Sobol indices by Saltelli and by
PCE, PCE accuracy), the model-discrepancy verdict on the paper's data
(:mod:`studies.discrepancy`), the fold-model speed (:mod:`studies.bench_model`) and a
provenance block.

Caching
-------
The paper study (minutes) and the discrepancy study are *file-cached*: after a run, the
report stamps a cache key into the study's ``summary.json`` (``provenance.report_cache``).
The key is a SHA-256 over

* the source of every file that determines the study's numbers (:data:`CACHE_SOURCES`:
  ``model/*.py`` and the study's own modules; for the discrepancy study also ``uq/*.py`` and
  the data file),
* the study configuration (``dataclasses.asdict``, without executor / store / output paths),
* ``model.model_version()`` and the versions of numpy, scipy and scikit-fem.

On the next report, if ``summary.json`` and every file the page embeds exist and the stamped
key equals the current one, the files are reused; otherwise (or with ``force``) the study is
re-run. A content hash rather than ``git describe`` is used because ``-dirty`` would
invalidate on any uncommitted edit anywhere, and a new commit that does not touch the model
would needlessly re-run minutes of FE solves.

The UQ study is not file-cached: it always runs, and its FE evaluations come from the
persistent run store (``.runs/foldq.sqlite``, keyed by :func:`studies.uq_fold.model_id`, a
hash of ``model/*.py``), so a warm re-run only re-does the analysis. ``force`` does not clear
the run store (delete the file to start from scratch). The benchmark always runs (a speed
measurement is not reused).

Run ``python -m studies.report`` (or ``foldq report``) for the full report.
"""

from __future__ import annotations

import base64
import concurrent.futures as cf
import dataclasses
import hashlib
import html
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path

import pandas as pd

from .provenance import code_version, provenance

__all__ = [
    "SECTIONS",
    "CACHE_SOURCES",
    "ReportConfig",
    "SectionStatus",
    "ReportResult",
    "ReportError",
    "cache_key",
    "find_chromium",
    "chromium_dump_dom",
    "chromium_screenshot",
    "run",
]

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
DEFAULT_STORE = ROOT / ".runs" / "foldq.sqlite"

#: Report sections, in page order (names accepted by ``ReportConfig.sections`` / ``force``).
SECTIONS = ("paper", "uq", "discrepancy", "bench")

#: Files (globs relative to the repository root) whose content determines each cached study.
CACHE_SOURCES = {
    "paper": ("model/*.py", "studies/paper.py", "studies/calibrate.py"),
    "discrepancy": ("model/*.py", "uq/*.py", "studies/discrepancy.py"),
}
#: Packages whose version enters the cache key (they can change the numbers).
CACHE_PACKAGES = ("numpy", "scipy", "scikit-fem")

#: Captions of known figures; every PNG a study writes is embedded, known ones first.
#: A cache is valid only while ``summary.json``, these files and every file listed in the
#: stamp (the study's outputs at stamp time) exist.
PAPER_FIGURES = {
    "fold_vs_thickness.png": "Fold angle vs gel and PDMS thickness (chosen setting); "
                             "printed samples and the paper's theta_a",
    "deformed_target_sample2.png": "Deformed hinges, target thickness and sample 2 (u_y)",
    "deformed_sample2_minavgmax.png": "Sample 2 with min / avg / max gel modulus",
}
PAPER_FILES = ("table2.csv",)
DISCREPANCY_FIGURES = {
    "residuals.png": "Baseline residuals (and those of the cause) vs each covariate",
    "before_after.png": "Predicted vs observed, baseline and extended model",
    "ranking.png": "Candidate mechanisms ranked by AICc / LOO RMSE",
}
DISCREPANCY_FILES = ("summary.txt", "candidates.csv")


@dataclass(frozen=True)
class ReportConfig:
    """What the report runs and where it writes.

    Attributes
    ----------
    results : Path
        Output folder: ``report.html`` and the studies' sub-folders (``paper/``, ``uq/``,
        ``discrepancy/``, ``bench_model.json``).
    sections : tuple of str
        Sections to run and show (a subset of :data:`SECTIONS`; page order is fixed).
    force : tuple of str
        Sections to recompute even when their cached files are valid (``"paper"``,
        ``"discrepancy"``; the UQ study and the benchmark always run).
    smoke : bool
        Every study at smoke size (tests; a few seconds each).
    store : Path or None
        Persistent run store of the UQ and discrepancy FE evaluations; None: no store.
    parallel : bool
        Run the paper study in a separate process while the UQ and discrepancy studies run
        (the paper study is serial; the others use a process pool). The benchmark runs first,
        alone, so its timings are not disturbed.
    screenshot : bool
        Save a headless-Chromium screenshot of the page to ``results/report.png`` (skipped with
        a warning when no Chromium is found).
    quiet : bool
        No progress bars.
    """

    results: Path = RESULTS
    sections: tuple[str, ...] = SECTIONS
    force: tuple[str, ...] = ()
    smoke: bool = False
    store: Path | None = DEFAULT_STORE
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


@dataclass(frozen=True)
class SectionStatus:
    """How one section was produced.

    Attributes
    ----------
    name : str
    cached : bool
        Files reused (valid cache key) instead of re-running the study.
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


# ------------------------------------------------------------------------------- caching
def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, float | int | str | bool) or x is None:
        return x
    if hasattr(x, "item"):  # numpy scalars
        return x.item()
    return repr(x)


def cache_key(section: str, config: dict, extra_files: tuple[Path, ...] = ()) -> str:
    """SHA-256 cache key of a cached study (see the module docstring for the rule).

    Parameters
    ----------
    section : {"paper", "discrepancy"}
    config : dict
        The study configuration that determines its numbers (JSON-serialisable after
        :func:`_jsonable`; paths and executors excluded by the caller).
    extra_files : tuple of Path
        Further inputs (e.g. the measured data file).

    Returns
    -------
    str
        64 hex digits.
    """
    from foldq import model

    h = hashlib.sha256()
    files = sorted({p for g in CACHE_SOURCES[section] for p in ROOT.glob(g)})
    for p in (*files, *extra_files):
        h.update(str(p.relative_to(ROOT) if p.is_relative_to(ROOT) else p.name).encode())
        h.update(hashlib.sha256(p.read_bytes()).digest())
    h.update(json.dumps(_jsonable(config), sort_keys=True).encode())
    h.update(model.model_version().encode())
    for pkg in CACHE_PACKAGES:
        try:
            h.update(f"{pkg}={metadata.version(pkg)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{pkg}=none".encode())
    return h.hexdigest()


def _stamped_key(summary: Path) -> str | None:
    try:
        d = json.loads(summary.read_text())
        return d["provenance"]["report_cache"]["key"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _stamp(summary: Path, key: str, seconds: float) -> None:
    """Write the cache key into ``summary.json`` (``provenance.report_cache``)."""
    d = json.loads(summary.read_text())
    files = sorted(p.name for p in summary.parent.iterdir()
                   if p.is_file() and p.suffix in (".png", ".csv", ".txt"))
    d.setdefault("provenance", {})["report_cache"] = {
        "key": key, "rule": "sha256 of CACHE_SOURCES, config, model_version, packages",
        "code_version": code_version(), "seconds": seconds, "files": files,
    }
    summary.write_text(json.dumps(d, indent=1, default=str))


def _cache_valid(folder: Path, files, key: str) -> bool:
    if not all((folder / f).is_file() for f in ("summary.json", *files)):
        return False
    if _stamped_key(folder / "summary.json") != key:
        return False
    stamp = json.loads((folder / "summary.json").read_text())["provenance"]["report_cache"]
    return all((folder / f).is_file() for f in stamp.get("files", ()))


def _figures(folder: Path, captions: dict[str, str]) -> list[tuple[Path, str]]:
    """Every PNG in ``folder``: the known ones (in ``captions`` order) first."""
    pngs = {p.name: p for p in sorted(folder.glob("*.png"))}
    known = [(pngs.pop(n), c) for n, c in captions.items() if n in pngs]
    return known + [(p, p.stem.replace("_", " ")) for p in pngs.values()]


# ------------------------------------------------------------------------------- studies
def _paper_config(cfg: ReportConfig):
    from .paper import PaperConfig

    return PaperConfig.smoke_size() if cfg.smoke else PaperConfig()


def _paper_key(cfg: ReportConfig) -> str:
    return cache_key("paper", dataclasses.asdict(_paper_config(cfg)))


def _run_paper(paper_config, out: Path, key: str) -> float:
    """Run and write the paper study, stamp the key (module level: runs in a worker)."""
    import warnings

    from . import paper

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN ratios of failed solves
        res = paper.run(paper_config)
    paper.write(res, out)
    seconds = time.perf_counter() - t0
    _stamp(out / "summary.json", key, seconds)
    return seconds


def _run_paper_worker(paper_config, out: Path, key: str) -> float:
    """:func:`_run_paper` in a worker process: errors come back as picklable RuntimeErrors.

    (An exception whose constructor takes keyword arguments, such as ``FoldSolveError``,
    cannot be unpickled by the parent and would break the pool.)
    """
    try:
        return _run_paper(paper_config, out, key)
    except Exception as err:
        log.exception("paper study failed")
        raise RuntimeError(f"{type(err).__name__}: {err}") from None


def _discrepancy_config(cfg: ReportConfig):
    from .discrepancy import DiscrepancyConfig

    out = cfg.results / "discrepancy"
    if cfg.smoke:
        return DiscrepancyConfig(out=out, store=cfg.store, mechanisms=("gel_modulus_scale",
                                 "swelling_scale"), grid_points=5, n_perm=199, n_boot=100)
    return DiscrepancyConfig(out=out, store=cfg.store, progress=not cfg.quiet)


def _discrepancy_key(dcfg) -> str:
    d = {k: v for k, v in dataclasses.asdict(dcfg).items()
         if k not in ("executor", "store", "out", "progress")}
    data = Path(dcfg.data) if isinstance(dcfg.data, str | Path) else None
    if data is None:
        raise ValueError("the report's discrepancy study needs a data file, not a DataFrame")
    d["data"] = data.name
    return cache_key("discrepancy", d, extra_files=(data,))


def _uq_config(cfg: ReportConfig):
    from .uq_fold import UQFoldConfig

    base = UQFoldConfig.smoke() if cfg.smoke else UQFoldConfig()
    return replace(base, store=cfg.store, out=cfg.results / "uq",
                   progress=not cfg.quiet and not cfg.smoke)


def _bench_config(cfg: ReportConfig):
    from .bench_model import BenchConfig

    out = cfg.results / "bench_model.json"
    return BenchConfig(repeats=2, warm_steps=2, out=out) if cfg.smoke else BenchConfig(out=out)


# ------------------------------------------------------------------------------- HTML
def _fmt(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v != v:  # NaN: not applicable, or a failed solve
            return "\u2014"
        return f"{v:.4g}"
    if isinstance(v, int):
        return str(v)
    return "" if v is None else str(v)


def _table(rows: list[dict], cls: str = "") -> str:
    """An HTML table of ``rows`` (dicts with the same keys)."""
    if not rows:
        return "<p>(empty)</p>"
    cols = list(rows[0])
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td{_cell_class(r.get(c))}>{html.escape(_fmt(r.get(c)))}</td>"
                         for c in cols) + "</tr>"
        for r in rows
    )
    klass = f' class="{cls}"' if cls else ""
    return f"<table{klass}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _cell_class(v) -> str:
    """Text cells are left-aligned (numbers right-aligned by the CSS)."""
    return ' class="s"' if isinstance(v, str) and not re.fullmatch(r"[-+0-9.eE ±]+", v) else ""


def _frame_rows(df: pd.DataFrame) -> list[dict]:
    return [{k: (None if pd.isna(v) else (v.item() if hasattr(v, "item") else v))
             for k, v in r.items()} for r in df.to_dict(orient="records")]


def _read_csv(path: Path) -> pd.DataFrame:
    """A results CSV (whose first line may be a ``# provenance`` comment)."""
    with open(path) as fh:
        skip = 1 if fh.readline().startswith("#") else 0
    return pd.read_csv(path, skiprows=skip)


def _img(path: Path | bytes, caption: str, half: bool = False) -> str:
    """A ``<figure>`` with the PNG at ``path`` (or the PNG bytes) as a base64 data URI."""
    raw = path if isinstance(path, bytes) else Path(path).read_bytes()
    data = base64.b64encode(raw).decode()
    if not data:
        raise ValueError(f"empty figure {path}")
    klass = ' class="half"' if half else ""
    return (f'<figure{klass}><img alt="{html.escape(caption)}" '
            f'src="data:image/png;base64,{data}"/>'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _section(sid: str, title: str, body: str, note: str = "") -> str:
    note_html = f'<p class="note">{html.escape(note)}</p>' if note else ""
    return f'<section id="{sid}"><h2>{html.escape(title)}</h2>{note_html}{body}</section>'


def _cache_note(status: SectionStatus | None, folder: Path) -> str:
    if status is None:
        return ""
    how = "reused from cache" if status.cached else "computed in this run"
    return f"{how} ({folder.name}/, key {(status.cache_key or '')[:12]})"


def _pick(df: pd.DataFrame, cols) -> pd.DataFrame:
    return df[[c for c in cols if c in df.columns]]


def _render_paper(folder: Path, status: SectionStatus | None = None) -> str:
    summ = json.loads((folder / "summary.json").read_text())
    rows = [{"quantity": r["quantity"], "paper": r["paper"], "foldq": r["foldq"],
             "gap": r["gap"]} for r in summ["summary"]]
    parts = []
    if summ.get("chosen"):
        chosen = ", ".join(f"{k} = {_fmt(v)}" for k, v in summ["chosen"].items())
        parts.append(f"<p>Chosen setting: {html.escape(chosen)}.</p>")
    if summ.get("theta_a_reading"):
        parts.append(f"<p>Reading of the paper's garbled theta_a list: "
                     f"{html.escape(str(summ['theta_a_reading']))}.</p>")
    half = (len(rows) + 1) // 2 if len(rows) > 30 else len(rows)
    parts.append("<div class='cols'>" + "".join(
        _table(rows[i:i + half], "repro") for i in range(0, len(rows), half)) + "</div>")
    if summ.get("bar"):
        bar = _pick(pd.DataFrame(summ["bar"]), ("row", "paper", "tol", "defaults", "gap",
                                                "pass", "closest_setting", "closest_value",
                                                "closest_pass"))
        parts.append("<h3>Reproduction bar (defaults; closest setting where they miss)</h3>"
                     + _table(_frame_rows(bar)))
    t2 = _pick(_read_csv(folder / "table2.csv"), (
        "sample", "h_gel", "h_pdms", "theta_min", "theta_avg", "theta_max", "ratio_min",
        "ratio_min_paper", "ratio_max", "ratio_max_paper", "theta_exp", "error_avg",
        "error_avg_paper"))
    parts.append("<h3>Table 2 (angles in deg)</h3>" + _table(_frame_rows(t2)))
    if (folder / "effects.csv").is_file():
        eff = _pick(_read_csv(folder / "effects.csv"), (
            "setting", "defensible", "theta_t", "s2_min", "s2_avg", "s2_max", "max_ratio_gap",
            "n_failed"))
        parts.append("<h3>One change at a time</h3>" + _table(_frame_rows(eff)))
    if summ.get("failures"):
        fails = _pick(pd.DataFrame(summ["failures"]), ("setting", "case", "E_gel", "reason"))
        parts.append("<h3>Failed solves (recorded, not raised)</h3>"
                     + _table(_frame_rows(fails)))
    prov = summ.get("provenance", {})
    secs = prov.get("seconds")
    if isinstance(secs, dict):
        secs = secs.get("total", sum(v for v in secs.values() if isinstance(v, int | float)))
    parts.append(f"<p class='note'>model {html.escape(str(prov.get('model_version')))}, "
                 f"study {_fmt(secs)} s</p>")
    figs = "".join(_img(p, cap) for p, cap in _figures(folder, PAPER_FIGURES))
    return (_section("reproduction", "Reproduction of Zhao et al. 2022 (paper | foldq | gap)",
                     "".join(parts), _cache_note(status, folder))
            + _section("fold-figures", "Fold angle and deformed shapes", figs))


def _band_png(band) -> bytes:
    """Band of the fold angle vs the swept thickness (quantiles, mean +/- sd), as PNG."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = band.to_frame()
    x = b.index.to_numpy(dtype=float)
    q = [c for c in b.columns if re.fullmatch(r"q[0-9.]+", c)]
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    if len(q) >= 2:
        ax.fill_between(x, b[q[0]], b[q[-1]], alpha=0.3, label=f"{q[0][1:]}-{q[-1][1:]} %")
    if len(q) >= 3:
        ax.plot(x, b[q[len(q) // 2]], "k-", label="median")
    ax.plot(x, b["mean"], "C1--", marker="o", ms=3, label="mean")
    ax.fill_between(x, b["mean"] - b["sd"], b["mean"] + b["sd"], alpha=0.2, color="C1",
                    label="mean +/- sd")
    ax.set_xlabel(f"{b.index.name} (mm)")
    ax.set_ylabel("fold angle (deg)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _render_uq(res, folder: Path) -> str:
    s = res.summary()
    b = res.band.to_frame()
    band = _section(
        "band", "Fold-angle band vs gel thickness",
        _img(_band_png(res.band), "Band of the fold angle vs target gel thickness "
             "(printing scatter + material uncertainty)", half=True)
        + _img(folder / "mc_hist.png", f"Monte Carlo at the printed thicknesses, "
               f"n = {res.config.n_mc}", half=True)
        + _table(_frame_rows(b.reset_index() if b.index.name else b)),
        f"band: {len(b)} thicknesses x {res.config.band_n} runs",
    )
    f = res.indices_frame()
    rows = [{"input": r.input,
             "S1 Saltelli": f"{r.saltelli_S1:.3f} ± {r.saltelli_S1_ci:.3f}",
             "S1 PCE": f"{r.pce_S1:.3f} ± {r.pce_S1_ci:.3f}",
             "ST Saltelli": f"{r.saltelli_ST:.3f} ± {r.saltelli_ST_ci:.3f}",
             "ST PCE": f"{r.pce_ST:.3f} ± {r.pce_ST_ci:.3f}"} for r in f.itertuples()]
    agree = s["pce_within_saltelli_ci"]
    n_agree = sum(v["S1"] + v["ST"] for v in agree.values())
    runs = _table([
        {"method": "Saltelli (sequential)", "FE runs": s["saltelli_runs"],
         "stopped by": s["saltelli_stopped_by"], "failed": s["failed"]["saltelli"]},
        {"method": "PCE (regression)", "FE runs": s["pce_runs"], "stopped by": "",
         "failed": s["failed"]["pce"]},
    ])
    sobol = _section(
        "sobol", "Sobol indices: Saltelli vs PCE (95 % CI half-widths)",
        runs + _table(rows, "sobol")
        + f"<p>PCE within the Saltelli CI for {n_agree} of {2 * len(agree)} indices.</p>"
        + _img(folder / "sobol.png", "First-order and total Sobol indices, both methods"),
    )
    pce = _section("pce", "PCE accuracy", _table([
        {"quantity": "order (chosen by LOO)", "value": s["pce_order"]},
        {"quantity": "LOO error (relative)", "value": s["pce_loo_error"]},
        {"quantity": "LOO RMSE (deg)", "value": s["pce_loo_rmse_deg"]},
        {"quantity": "FE runs", "value": s["pce_runs"]},
    ]))
    return band + sobol + pce


def _render_discrepancy(folder: Path, status: SectionStatus | None = None) -> str:
    d = json.loads((folder / "summary.json").read_text())
    text = (folder / "summary.txt").read_text().strip()
    cause = d.get("cause")
    verdict = (f"cause: {cause}" if cause else "no single mechanism retained")
    cand = _read_csv(folder / "candidates.csv")
    ccols = [c for c in ("rank", "name", "params", "estimate", "aicc", "delta_aicc",
                         "akaike_weight", "loo_rmse_deg", "loo_rmse", "lr_p", "p_adjusted",
                         "cause") if c in cand.columns]
    gain = d.get("gain") or {}
    grows = []
    for k, m in gain.items():
        if isinstance(m, dict) and "baseline" in m:
            grows.append({"metric": k, "baseline": m.get("baseline"),
                          "extended": m.get("extended"), "difference": m.get("difference"),
                          "difference CI": _fmt_ci(m.get("difference_ci"))})
    base = d.get("baseline", {})
    brow = {k: v for k, v in base.items() if not isinstance(v, dict | list)}
    body = (
        f'<p class="verdict"><b>Verdict:</b> {html.escape(verdict)}</p>'
        f"<pre>{html.escape(text)}</pre>"
        + "<h3>Baseline</h3>" + _table([brow])
        + "<h3>Candidates (ranked by AICc)</h3>" + _table(_frame_rows(cand[ccols]))
        + f"<h3>Gain of the extended model ({html.escape(str(gain.get('model', '-')))}, "
          f"out of sample)</h3>" + (_table(grows) if grows else "<p>(no gain computed)</p>")
        + "".join(_img(p, cap) for p, cap in _figures(folder, DISCREPANCY_FIGURES))
    )
    return _section("discrepancy", "Model discrepancy on the paper's samples", body,
                    _cache_note(status, folder))


def _fmt_ci(ci) -> str:
    if not ci or len(ci) != 2 or any(v is None for v in ci):
        return ""
    return f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def _render_bench(d: dict) -> str:
    rows = [
        {"quantity": "median s per solve from rest", "value": d["median_s_cold"],
         "target": 0.3},
        {"quantity": "median s per warm-started solve", "value": d["median_s_warm"],
         "target": 0.1},
        {"quantity": "Newton iterations (from rest)", "value": d["newton_iterations_cold"],
         "target": None},
        {"quantity": "DOFs", "value": d["ndof"], "target": None},
        {"quantity": "s per factorisation + solve", "value": d["factorization_s"],
         "target": None},
        {"quantity": "time / (iterations x factorisation)", "value": d["floor_ratio_cold"],
         "target": 4.0},
    ]
    return _section("speed", "Fold model speed", _table(rows))


CSS = """body{font-family:sans-serif;max-width:1120px;margin:1.5em auto;padding:0 1em;color:#222}
h2{border-bottom:2px solid #ccd;padding-bottom:2px;margin-top:1.6em}h3{margin-bottom:0.3em}
table{border-collapse:collapse;margin:0.6em 0;font-size:13px}
td,th{border:1px solid #bbb;padding:2px 7px;text-align:right}
td:first-child,th:first-child,td.s{text-align:left}th{background:#eee}
figure{display:block;margin:0.6em 0;max-width:100%}
figure.half{display:inline-block;vertical-align:top;max-width:49%;margin-right:0.5%}
img{max-width:100%;height:auto}
figcaption{font-size:12px;color:#555}.note{color:#666;font-size:12px}
.error{background:#fdd;border:1px solid #c66;padding:0.5em}
.verdict{font-size:16px}nav a{margin-right:1em}
.cols table{display:inline-table;vertical-align:top;margin-right:1.5em}
pre{background:#f6f6f6;padding:0.8em;overflow:auto;font-size:12px;white-space:pre-wrap}"""

#: Marks the page once every image has decoded (checked by the browser test).
IMAGES_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.every(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.dataset.imagesOk = ok ? 'true' : 'false';
  document.body.dataset.imagesLoaded = String(imgs.filter(
    function (i) { return i.complete && i.naturalWidth > 0; }).length);
  document.body.dataset.imagesTotal = String(imgs.length);
});
</script>"""

_NAV = {"paper": (("reproduction", "Reproduction"), ("fold-figures", "Figures")),
        "uq": (("band", "Band"), ("sobol", "Sobol"), ("pce", "PCE")),
        "discrepancy": (("discrepancy", "Discrepancy"),), "bench": (("speed", "Speed"),)}


def _page(parts: list[str], sections: tuple[str, ...], prov: dict) -> str:
    nav = "".join(f'<a href="#{sid}">{t}</a>' for s in sections for sid, t in _NAV[s])
    nav += '<a href="#provenance">Provenance</a>'
    return (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<title>foldq report</title>"
        f"<style>{CSS}</style></head><body><h1>foldq report</h1>"
        f"<p class='note'>{html.escape(prov['created'])}, code "
        f"{html.escape(str(prov['code_version']))}, wall {prov['wall_s']:.1f} s</p>"
        f"<nav>{nav}</nav>"
        + "".join(parts)
        + _section("provenance", "Provenance",
                   "<pre id='provenance-json'>" + html.escape(json.dumps(prov, indent=2))
                   + "</pre>")
        + IMAGES_SCRIPT + "</body></html>"
    )


# ------------------------------------------------------------------------------- chromium
def find_chromium() -> str | None:
    """Path of a Chromium executable (``/usr/bin/chromium`` or on PATH), or None."""
    if Path("/usr/bin/chromium").is_file() and os.access("/usr/bin/chromium", os.X_OK):
        return "/usr/bin/chromium"
    for name in ("chromium", "chromium-browser", "chrome-headless-shell"):
        p = shutil.which(name)
        if p:
            return p
    return None


def _chromium(args: list[str], page: Path, timeout: float) -> subprocess.CompletedProcess:
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("no Chromium found (/usr/bin/chromium or chromium on PATH)")
    with tempfile.TemporaryDirectory(prefix="foldq-chromium-") as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--hide-scrollbars",
               f"--user-data-dir={profile}", *args, Path(page).resolve().as_uri()]
        log.info("chromium: %s", " ".join(cmd))
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              check=True)


def chromium_dump_dom(page: Path, timeout: float = 60.0) -> str:
    """The DOM of ``page`` after load (and after :data:`IMAGES_SCRIPT` ran), as HTML."""
    return _chromium(["--virtual-time-budget=5000", "--dump-dom"], page, timeout).stdout


def chromium_screenshot(page: Path, png: Path, width: int = 1200, height: int = 3000,
                        timeout: float = 60.0) -> Path:
    """Screenshot of the top ``width`` x ``height`` px of ``page`` to ``png``."""
    png = Path(png).resolve()
    _chromium([f"--screenshot={png}", f"--window-size={width},{height}",
               "--virtual-time-budget=5000"], page, timeout)
    if not png.is_file() or png.stat().st_size == 0:
        raise RuntimeError(f"chromium wrote no screenshot to {png}")
    return png


# ------------------------------------------------------------------------------- run
def _error_box(sid: str, title: str, err: BaseException) -> str:
    return _section(sid, title, f'<p class="error">{html.escape(type(err).__name__)}: '
                                f"{html.escape(str(err))}</p>")


def run(config: ReportConfig | None = None) -> ReportResult:
    """Run the configured sections and write ``report.html``.

    Parameters
    ----------
    config : ReportConfig, optional
        ``ReportConfig()`` is the full report into ``results/``;
        ``ReportConfig.smoke_size(tmp)`` the test size.

    Returns
    -------
    ReportResult

    Raises
    ------
    ReportError
        After writing the page, when a section failed (the page shows the error).
    """
    cfg = config or ReportConfig()
    res_dir = Path(cfg.results)
    res_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    html_parts: dict[str, str] = {}
    status: dict[str, SectionStatus] = {}
    extra: dict[str, dict] = {}
    titles = {"paper": ("reproduction", "Reproduction of Zhao et al. 2022"),
              "uq": ("band", "Fold-angle uncertainty"),
              "discrepancy": ("discrepancy", "Model discrepancy"),
              "bench": ("speed", "Fold model speed")}

    def fail(name, err, t_start, key=None):
        log.error("report section %s failed: %s: %s", name, type(err).__name__, err)
        log.debug("traceback", exc_info=err)
        html_parts[name] = _error_box(*titles[name], err)
        status[name] = SectionStatus(name, False, time.perf_counter() - t_start, key,
                                     f"{type(err).__name__}: {err}")

    # 1. benchmark first, alone on the machine
    if "bench" in cfg.sections:
        ts = time.perf_counter()
        try:
            from . import bench_model

            log.info("report: model benchmark")
            d = bench_model.run(_bench_config(cfg)).to_dict()
            html_parts["bench"] = _render_bench(d)
            status["bench"] = SectionStatus("bench", False, time.perf_counter() - ts)
        except Exception as err:  # shown on the page, raised at the end
            fail("bench", err, ts)

    # 2. paper study: cached, else in a worker process (or inline) while the others run
    paper_dir = res_dir / "paper"
    paper_job = None
    pool = None
    if "paper" in cfg.sections:
        ts_paper = time.perf_counter()
        try:
            pkey = _paper_key(cfg)
            paper_cached = ("paper" not in cfg.force
                            and _cache_valid(paper_dir, PAPER_FILES, pkey))
            paper_s = time.perf_counter() - ts_paper  # run time of the study (0 if cached)
            if paper_cached:
                log.info("report: paper study reused from %s", paper_dir)
            elif cfg.parallel:
                log.info("report: paper study started in a worker process")
                pool = cf.ProcessPoolExecutor(max_workers=1)
                paper_job = pool.submit(_run_paper_worker, _paper_config(cfg), paper_dir, pkey)
            else:
                log.info("report: paper study")
                paper_s += _run_paper(_paper_config(cfg), paper_dir, pkey)
        except Exception as err:
            fail("paper", err, ts_paper)

    try:
        # 3. UQ study through the persistent run store
        if "uq" in cfg.sections:
            ts = time.perf_counter()
            try:
                from . import uq_fold

                ucfg = _uq_config(cfg)
                log.info("report: UQ study (store %s)", ucfg.store)
                ures = uq_fold.run(ucfg)
                html_parts["uq"] = _render_uq(ures, Path(ucfg.out))
                status["uq"] = SectionStatus("uq", False, time.perf_counter() - ts)
                extra["uq"] = {"seed": ucfg.seed, "store": ures.store_stats,
                               "n_mc": ucfg.n_mc, "saltelli_runs": int(ures.saltelli.n_evals),
                               "pce_runs": int(ures.pce.n_evals), "wall_s": ures.wall_s}
            except Exception as err:
                fail("uq", err, ts)

        # 4. discrepancy study on the paper's data, cached
        if "discrepancy" in cfg.sections:
            ts = time.perf_counter()
            dkey = None
            try:
                from . import discrepancy

                dcfg = _discrepancy_config(cfg)
                ddir = Path(dcfg.out)
                dkey = _discrepancy_key(dcfg)
                cached = ("discrepancy" not in cfg.force
                          and _cache_valid(ddir, DISCREPANCY_FILES, dkey))
                if cached:
                    log.info("report: discrepancy study reused from %s", ddir)
                else:
                    log.info("report: discrepancy study")
                    tr = time.perf_counter()
                    discrepancy.run(dcfg)
                    _stamp(ddir / "summary.json", dkey, time.perf_counter() - tr)
                st = SectionStatus("discrepancy", cached, time.perf_counter() - ts, dkey)
                html_parts["discrepancy"] = _render_discrepancy(ddir, st)
                status["discrepancy"] = replace(st, seconds=time.perf_counter() - ts)
                extra["discrepancy"] = {"seed": dcfg.seed, "grid_points": dcfg.grid_points,
                                        "mechanisms": list(dcfg.mechanisms)}
            except Exception as err:
                fail("discrepancy", err, ts, dkey)

        # 5. collect the paper study
        if "paper" in cfg.sections and "paper" not in status:
            try:
                if paper_job is not None:
                    paper_s = paper_job.result()
                tr = time.perf_counter()
                st = SectionStatus("paper", paper_cached, paper_s, pkey)
                html_parts["paper"] = _render_paper(paper_dir, st)
                status["paper"] = replace(st, seconds=paper_s + time.perf_counter() - tr)
                extra["paper"] = {"seed": _paper_config(cfg).seed,
                                  "smoke": _paper_config(cfg).smoke}
            except Exception as err:
                fail("paper", err, ts_paper, pkey)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    order = [s for s in SECTIONS if s in cfg.sections]
    wall = time.perf_counter() - t0
    prov = provenance(_jsonable(dataclasses.asdict(cfg)))
    prov["seeds"] = {k: v.get("seed") for k, v in extra.items() if "seed" in v}
    prov["studies"] = extra
    prov["sections"] = {s: status[s].to_dict() for s in order}
    prov["run_store"] = {"path": None if cfg.store is None else str(cfg.store),
                         **(extra.get("uq", {}).get("store") or {})}
    prov["cache_rule"] = ("paper and discrepancy files reused when summary.json carries the "
                          "sha256 of " + "; ".join(f"{k}: {', '.join(v)}"
                                                   for k, v in CACHE_SOURCES.items())
                          + " + study config + model_version + "
                          + ", ".join(CACHE_PACKAGES))
    prov["wall_s"] = wall
    page = _page([html_parts[s] for s in order], tuple(order), prov)
    out = res_dir / "report.html"
    out.write_text(page)
    log.info("wrote %s (%.1f s)", out, wall)

    shot = None
    if cfg.screenshot:
        if find_chromium() is None:
            log.warning("no Chromium found: no screenshot of the report")
        else:
            try:
                shot = chromium_screenshot(out, res_dir / "report.png",
                                           height=_page_height_estimate(page))
            except (OSError, subprocess.SubprocessError, RuntimeError) as err:
                log.warning("screenshot failed: %s", err)
    result = ReportResult(out, tuple(status[s] for s in order), wall, shot, prov)
    failed = [s.name for s in result.sections if s.error]
    if failed:
        raise ReportError(f"report written to {out}, but section(s) failed: "
                          + "; ".join(f"{s}: {status[s].error}" for s in failed))
    return result


def _page_height_estimate(page: str) -> int:
    """A window height (px) that fits the whole page (screenshots capture the viewport)."""
    n_img = len(re.findall(r"<img ", page))
    n_rows = len(re.findall(r"<tr>", page))
    n_lines = page.count("\n")  # mostly the provenance block
    return int(min(16000, max(3000, 1200 + 330 * n_img + 21 * n_rows + 15 * n_lines)))


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    r = run()
    log.info("%s", json.dumps(r.to_dict(), indent=2))
