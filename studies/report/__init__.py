"""``make report`` / ``foldq report``: run the studies and write one self-contained page.

The page (figures embedded as base64 PNG, no external resources) has, in order: a short
summary (prediction at the target, which inputs matter, distance from the paper and from the
measurements, with the caveats of the verdict), the reproduction of Zhao et al. 2022
(:mod:`studies.paper`), the fold-angle uncertainty study (:mod:`studies.uq_fold`: input
distributions, Monte Carlo summary, band, Sobol indices by PCE with a Saltelli check, PCE
accuracy), the model-discrepancy verdict (:mod:`studies.discrepancy`), the fold-model speed
and a provenance block. Every section is rendered from the study's result object.

Modules: :mod:`.spec` (config and result), :mod:`.runner` (what runs when), :mod:`.cache`
(result cache keyed like the run store), :mod:`.html` (tables, figures, page),
:mod:`.labels` (human labels), :mod:`.summary`, :mod:`.paper_section`,
:mod:`.uq_section`, :mod:`.discrepancy_section`, :mod:`.browser` (headless Chromium).
"""

from .browser import chromium_dump_dom, chromium_screenshot, find_chromium
from .cache import key as cache_key
from .runner import run
from .spec import SECTIONS, ReportConfig, ReportError, ReportResult, SectionStatus

__all__ = ["SECTIONS", "ReportConfig", "SectionStatus", "ReportResult", "ReportError",
           "cache_key", "find_chromium", "chromium_dump_dom", "chromium_screenshot", "run"]
