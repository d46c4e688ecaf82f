"""Run the report's studies (cached ones reused), write their files and the page.

Order: the model benchmark first (alone on the machine), then the paper study and after it the
discrepancy study in one worker process while the UQ study runs in this one (the UQ study is
the longest, so the other two finish beside it); every section is rendered from the study's
result object. The paper, discrepancy and benchmark results are kept in the
report cache (:mod:`studies.report.cache`); the UQ study always re-runs its analysis, its FE
runs come from the run store.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import logging
import os
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

from .. import io
from ..provenance import model_store_id, provenance
from . import cache
from .browser import chromium_screenshot, find_chromium
from .discrepancy_section import NAV as DISC_NAV
from .discrepancy_section import render_discrepancy
from .html import esc, page, page_height_estimate, section
from .paper_section import NAV as PAPER_NAV
from .paper_section import render_paper
from .spec import SECTIONS, ReportConfig, ReportError, ReportResult, SectionStatus
from .summary import bench_section, render_summary
from .uq_section import NAV as UQ_NAV
from .uq_section import render_uq

__all__ = ["run", "paper_config", "uq_config", "discrepancy_config", "bench_config"]

log = logging.getLogger(__name__)

_TITLES = {"paper": ("reproduction", "Reproduction of Zhao et al. 2022"),
           "uq": ("uq-inputs", "Fold-angle uncertainty"),
           "discrepancy": ("discrepancy", "Model discrepancy"),
           "bench": ("speed", "Fold model speed")}
_NAV = {"paper": PAPER_NAV, "uq": UQ_NAV, "discrepancy": DISC_NAV, "bench": (("speed", "Speed"),)}
TIMING_FILE = "report_timing.json"


# --------------------------------------------------------------------------- study configs
def paper_config(cfg: ReportConfig):
    from ..paper import PaperConfig

    base = PaperConfig.smoke_size() if cfg.smoke else PaperConfig()
    # its 2D solves in the run store (a rerun after a code change of the study is nearly
    # free); its bar on the second line, under the UQ study's
    return replace(base, store=cfg.store, progress=not cfg.quiet and not cfg.smoke)


def uq_config(cfg: ReportConfig):
    from ..uq_fold import UQFoldConfig

    base = UQFoldConfig.smoke() if cfg.smoke else UQFoldConfig()
    # from-rest solves: warm-started batches reached other equilibria for a few points
    # (6 of 512 Monte Carlo points moved by 0.01-3 deg), so the report does not use them
    return replace(base, store=cfg.store, progress=not cfg.quiet and not cfg.smoke)


def discrepancy_config(cfg: ReportConfig):
    from ..discrepancy import DiscrepancyConfig

    if cfg.smoke:
        return DiscrepancyConfig(store=cfg.store, mechanisms=("gel_modulus_scale",
                                 "swelling_scale"), grid_points=5, n_perm=199, n_boot=100)
    return DiscrepancyConfig(store=cfg.store, progress=not cfg.quiet)


def bench_config(cfg: ReportConfig):
    from ..bench_model import BenchConfig

    return BenchConfig(repeats=2, warm_steps=2, out=None) if cfg.smoke else \
        BenchConfig(repeats=5, out=None)


def _run_paper(paper_cfg, position: int = 0):
    """The paper study (module level: runs in a worker process; errors come back picklable).

    ``position``: line of its progress bar (1 beside the UQ study's bar)."""
    from .. import paper

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # NaN ratios of failed solves
            return paper.run(paper_cfg, progress_position=position)
    except Exception as err:  # FoldSolveError's constructor does not unpickle
        raise RuntimeError(f"{type(err).__name__}: {err}") from None


def _run_discrepancy(dcfg):
    """The discrepancy study in the worker process (after the paper study)."""
    from .. import discrepancy

    try:  # as bytes: its candidates' predictors are closures, which only dill sends
        return cache.dumps(discrepancy.run(dcfg))
    except Exception as err:  # noqa: BLE001 - re-raised picklable, shown on the page
        raise RuntimeError(f"{type(err).__name__}: {err}") from None


# --------------------------------------------------------------------------- sections
class _Run:
    """State of one report run: results, statuses, rendered parts."""

    def __init__(self, cfg: ReportConfig):
        self.cfg = cfg
        self.out = Path(cfg.results)
        self.results: dict = {}
        self.status: dict[str, SectionStatus] = {}
        self.parts: dict[str, str] = {}
        self.extra: dict[str, dict] = {}

    def say(self, text: str) -> None:
        log.info("report: %s", text)
        if not self.cfg.quiet:
            print(f"report: {text}", file=sys.stderr, flush=True)

    def fail(self, name: str, err: BaseException, t0: float, key: str | None = None) -> None:
        log.error("report section %s failed: %s: %s", name, type(err).__name__, err)
        log.debug("traceback", exc_info=err)
        sid, title = _TITLES[name]
        self.parts[name] = section(sid, title, f'<p class="error">{esc(type(err).__name__)}: '
                                               f"{esc(str(err))}</p>")
        self.status[name] = SectionStatus(name, False, time.perf_counter() - t0, key,
                                          f"{type(err).__name__}: {err}")

    def cached(self, name: str, key: str):
        if name in self.cfg.force:
            return None
        return cache.load(self.cfg.cache_dir, name, key)

    def done(self, name: str, res, key: str | None, was_cached: bool, t0: float) -> None:
        self.results[name] = res
        self.status[name] = SectionStatus(name, was_cached, time.perf_counter() - t0, key)
        if key is not None and not was_cached:
            cache.save(self.cfg.cache_dir, name, key, res)
        self.say(f"{name}: " + ("reused from the report cache (same model, code and config)"
                                if was_cached else "computed")
                 + f" ({time.perf_counter() - t0:.1f} s)")


def _bench(r: _Run) -> None:
    from .. import bench_model

    t0 = time.perf_counter()
    bcfg = bench_config(r.cfg)
    key = cache.key("bench", bcfg) + os.uname().nodename
    res = r.cached("bench", key)
    hit = res is not None
    if not hit:
        r.say("bench: timing the fold model (alone on the machine)")
        res = bench_model.run(bcfg).to_dict()
    io.write_json(r.out / "bench_model.json", res, root=r.out, indent=1)
    r.parts["bench"] = bench_section(res)
    r.done("bench", res, key, hit, t0)


def _uq(r: _Run) -> None:
    from .. import uq_fold

    t0 = time.perf_counter()
    ucfg = uq_config(r.cfg)
    res = uq_fold.run(ucfg, dependence_cache=r.cfg.cache_dir)
    uq_fold.write(res, r.out / "uq")
    r.parts["uq"] = render_uq(res)
    r.extra["uq"] = {"seed": ucfg.seed, "store": res.store_stats, "n_mc": ucfg.n_mc,
                     "saltelli_runs": int(res.saltelli.n_evals),
                     "pce_runs": int(res.pce.n_evals), "wall_s": res.wall_s,
                     "timing_kind": res.timing_kind}
    r.done("uq", res, None, False, t0)


def _discrepancy_key(cfg: ReportConfig) -> str:
    dcfg = discrepancy_config(cfg)
    return cache.key("discrepancy", dcfg, (Path(dcfg.data),))


def _discrepancy(r: _Run, job: cf.Future | None = None, t0: float | None = None,
                 cached=None) -> None:
    """The discrepancy section: from the cache (``cached``: a hit already read), from ``job``
    (the worker), or computed here."""
    from .. import discrepancy

    t0 = time.perf_counter() if t0 is None else t0
    dcfg = discrepancy_config(r.cfg)
    key = _discrepancy_key(r.cfg)
    try:
        res = cached if cached is not None or job is not None else r.cached("discrepancy", key)
        hit = res is not None
        if job is not None:
            res = cache.loads(job.result())
        elif not hit:
            r.say("discrepancy: fitting the candidate mechanisms")
            res = discrepancy.run(dcfg)
        discrepancy.write(res, r.out / "discrepancy")
        r.parts["discrepancy"] = render_discrepancy(res)
        r.extra["discrepancy"] = {"seed": dcfg.seed, "grid_points": dcfg.grid_points,
                                  "mechanisms": list(dcfg.mechanisms)}
        r.done("discrepancy", res, key, hit, t0)
    except Exception as err:  # shown on the page, raised at the end
        r.fail("discrepancy", err, t0, key)


def _hypotheses(path: Path):
    """The model-form table written by ``python -m foldq.studies.hypotheses``, if present."""
    from .. import hypotheses

    if not path.is_file():
        return None
    try:
        return hypotheses.load(path)
    except (ValueError, KeyError, OSError) as err:
        log.warning("model-form table %s not shown: %s", path, err)
        return None


def _paper_finish(r: _Run, res, key: str, hit: bool, t0: float) -> None:
    from .. import paper

    paper.write(res, r.out / "paper")
    r.parts["paper"] = render_paper(res, _hypotheses(r.out / "paper" / "hypotheses.csv"))
    pc = paper_config(r.cfg)
    r.extra["paper"] = {"seed": pc.seed, "smoke": pc.smoke}
    r.done("paper", res, key, hit, t0)


# --------------------------------------------------------------------------- run
def run(config: ReportConfig | None = None) -> ReportResult:
    """Run the configured sections and write ``report.html`` into ``config.results``.

    Raises
    ------
    ReportError
        After writing the page, when a section failed (the page shows the error).
    """
    cfg = config or ReportConfig()
    r = _Run(cfg)
    r.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    load0 = os.getloadavg()
    if "bench" in cfg.sections:
        t0 = time.perf_counter()
        try:
            _bench(r)
        except Exception as err:  # noqa: BLE001 - shown on the page
            r.fail("bench", err, t0)
    pool, job, djob, pkey, t_paper = None, None, None, None, time.perf_counter()
    if "paper" in cfg.sections:
        try:
            pkey = cache.key("paper", paper_config(cfg))
            hit = r.cached("paper", pkey)
            if hit is not None:
                _paper_finish(r, hit, pkey, True, t_paper)
            elif cfg.parallel:
                r.say("paper: started in a worker process (a few minutes from cold)")
                pool = cf.ProcessPoolExecutor(max_workers=1)
                job = pool.submit(_run_paper, paper_config(cfg), 1)
            else:
                _paper_finish(r, _run_paper(paper_config(cfg)), pkey, False, t_paper)
        except Exception as err:  # noqa: BLE001
            r.fail("paper", err, t_paper, pkey)
    t_disc, dhit = time.perf_counter(), None
    if "discrepancy" in cfg.sections and cfg.parallel:
        try:  # not cached: queued in the worker behind the paper study
            dhit = r.cached("discrepancy", _discrepancy_key(cfg))
            if dhit is None:
                pool = pool or cf.ProcessPoolExecutor(max_workers=1)
                r.say("discrepancy: queued in the worker process")
                djob = pool.submit(_run_discrepancy, discrepancy_config(cfg))
        except Exception as err:  # noqa: BLE001
            r.fail("discrepancy", err, t_disc)
    try:
        if "uq" in cfg.sections:
            t0 = time.perf_counter()
            try:
                _uq(r)
            except Exception as err:  # noqa: BLE001
                r.fail("uq", err, t0)
        if "discrepancy" in cfg.sections and "discrepancy" not in r.status:
            try:
                _discrepancy(r, djob, t_disc if djob is not None else None, dhit)
            except Exception as err:  # noqa: BLE001
                r.fail("discrepancy", err, t_disc)
        if job is not None:
            try:
                _paper_finish(r, job.result(), pkey, False, t_paper)
            except Exception as err:  # noqa: BLE001
                r.fail("paper", err, t_paper, pkey)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return _finish(r, time.perf_counter() - t_start, load0)


def _timing(r: _Run, wall: float, load0) -> dict:
    """Record this run in ``report_timing.json`` as cold (nothing cached, empty store) or
    warm (everything cached, nothing computed); the other entry is kept."""
    path = r.out / TIMING_FILE
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        old = {}
    uq = r.extra.get("uq", {})
    st = r.status.values()
    full = set(r.cfg.sections) == set(SECTIONS) and not any(s.error for s in st)
    kind = None
    if full and uq.get("timing_kind") == "cold" and not any(s.cached for s in st):
        kind = "cold"
    elif full and uq.get("timing_kind") == "warm" and all(
            s.cached for s in st if s.name != "uq"):
        kind = "warm"
    if kind:
        prov = provenance()
        old[kind] = {"wall_s": wall, "created": prov["created"],
                     "code_version": prov["code_version"],
                     "load_average": [round(x, 2) for x in (*load0, *os.getloadavg())],
                     "load_average_note": "1/5/15-min load at the start, then at the end",
                     "cpus": os.cpu_count(), "smoke": r.cfg.smoke}
        io.write_json(path, old, indent=1)
    return old


def _finish(r: _Run, wall: float, load0) -> ReportResult:
    cfg = r.cfg
    order = [s for s in SECTIONS if s in cfg.sections]
    timing = _timing(r, wall, load0)
    d = {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(cfg).items()}
    prov = provenance(d)
    prov.update(seeds={k: v.get("seed") for k, v in r.extra.items() if "seed" in v},
                studies=r.extra, sections={s: r.status[s].to_dict() for s in order},
                run_store={"path": None if cfg.store is None else str(cfg.store),
                           **(r.extra.get("uq", {}).get("store") or {})},
                model_id=model_store_id(),
                cache_rule="paper, discrepancy and benchmark results reused from "
                           f"{cfg.cache_dir} when their key matches: {cache.__doc__.split(':')[0]}",
                wall_s=wall, cold_wall_s=timing.get("cold"), warm_wall_s=timing.get("warm"))
    nav = [("summary", "Summary")] + [x for s in order for x in _NAV[s]]
    text = page([render_summary(r.results)] + [r.parts[s] for s in order], nav, prov)
    out = r.out / "report.html"
    io.write_text(out, text, root=r.out)  # atomic: a killed run leaves the previous page
    r.say(f"wrote {out} ({wall:.1f} s)")
    shot = None
    if cfg.screenshot:
        if find_chromium() is None:
            log.warning("no Chromium found: no screenshot of the report")
        else:
            try:
                shot = chromium_screenshot(out, r.out / "report.png",
                                           height=page_height_estimate(text))
            except (OSError, RuntimeError, Exception) as err:  # noqa: BLE001
                log.warning("screenshot failed: %s", err)
    result = ReportResult(out, tuple(r.status[s] for s in order), wall, shot, prov)
    failed = [s.name for s in result.sections if s.error]
    if failed:
        raise ReportError(f"report written to {out}, but section(s) failed: "
                          + "; ".join(f"{s}: {r.status[s].error}" for s in failed))
    return result
