"""The report at smoke size: every section, tables, embedded figures, caching, Chromium."""

from __future__ import annotations

import base64
import json
import re
import time
import warnings
from dataclasses import replace

import pytest
from foldq.studies import report
from foldq.studies.report import ReportConfig

SECTION_IDS = ("reproduction", "fold-figures", "band", "sobol", "pce", "discrepancy",
               "speed", "provenance")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The smoke report run twice into one folder: cold, then warm (caches and store)."""
    out = tmp_path_factory.mktemp("report")
    cfg = ReportConfig.smoke_size(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        t0 = time.perf_counter()
        cold = report.run(cfg)
        t_cold = time.perf_counter() - t0
        warm = report.run(cfg)
        t_warm = time.perf_counter() - t0 - t_cold
    return {"out": out, "cold": cold, "warm": warm, "t_cold": t_cold, "t_warm": t_warm,
            "html": cold.path.read_text(), "html_warm": warm.path.read_text()}


def _images(page: str) -> list[str]:
    return re.findall(r"<img\b[^>]*>", page)


def test_every_section_table_and_figure(smoke):
    page = smoke["html"]
    assert page.startswith("<!doctype html>") and page.rstrip().endswith("</html>")
    for sid in SECTION_IDS:
        assert f'<section id="{sid}">' in page, sid
    # no section failed and nothing is fetched from outside the page
    assert 'class="error"' not in page
    assert not re.search(r'(src|href)="(https?:|file:|//)', page)
    # tables: reproduction (paper | foldq | gap), Sobol with both methods, the others
    assert page.count("<table") >= 10
    repro = "".join(re.findall(r'<table class="repro">.*?</table>', page, re.S))
    assert "<th>paper</th><th>foldq</th><th>gap</th>" in repro
    assert "theta_t" in repro and "sample2_theta_avg" in repro
    sobol = re.search(r'<section id="sobol">.*?</section>', page, re.S).group(0)
    assert "Saltelli" in sobol and "PCE" in sobol and "FE runs" in sobol and "±" in sobol
    pce = re.search(r'<section id="pce">.*?</section>', page, re.S).group(0)
    assert "LOO error" in pce and "order" in pce
    disc = re.search(r'<section id="discrepancy">.*?</section>', page, re.S).group(0)
    assert "Verdict" in disc and "Gain" in disc
    # every figure is a non-empty, decodable PNG data URI
    for sid in ("fold-figures", "band", "sobol", "discrepancy"):
        sec = re.search(rf'<section id="{sid}">.*?</section>', page, re.S).group(0)
        assert _images(sec), f"no figure in section {sid}"
    imgs = _images(page)
    for tag in imgs:
        m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', tag)
        assert m, tag[:120]
        assert base64.b64decode(m.group(1)).startswith(PNG)
    # provenance: code version, packages, seeds, run-store statistics, wall time
    prov = smoke["cold"].provenance
    assert prov["code_version"] and prov["packages"]["numpy"]
    assert set(prov["seeds"]) >= {"paper", "uq", "discrepancy"}
    assert prov["run_store"]["n_ok"] > 0 and prov["wall_s"] > 0
    shown = re.search(r"<pre id='provenance-json'>(.*?)</pre>", page, re.S).group(1)
    assert json.loads(shown.replace("&quot;", '"').replace("&#x27;", "'")
                      .replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"))
    # the smoke report writes only into its folder, and takes no screenshot
    assert smoke["cold"].screenshot is None and not (smoke["out"] / "report.png").exists()


def test_cache_key_is_deterministic(smoke):
    cfg = ReportConfig.smoke_size(smoke["out"])
    assert report._paper_key(cfg) == report._paper_key(cfg)
    assert report._paper_key(cfg) != report._paper_key(replace(cfg, smoke=False))
    dcfg = report._discrepancy_config(cfg)
    assert report._discrepancy_key(dcfg) == report._discrepancy_key(replace(dcfg, store=None))
    assert report._discrepancy_key(dcfg) != report._discrepancy_key(replace(dcfg, seed=1))


def test_warm_rerun_reuses_caches(smoke):
    cold, warm = smoke["cold"], smoke["warm"]
    assert not cold.status("paper").cached and not cold.status("discrepancy").cached
    if any(warm.status(s).cache_key != cold.status(s).cache_key
           for s in ("paper", "discrepancy")):
        pytest.skip("model or study sources were edited while the test ran (keys changed)")
    assert warm.status("paper").cached and warm.status("discrepancy").cached
    assert warm.status("paper").cache_key == cold.status("paper").cache_key
    assert warm.provenance["studies"]["uq"]["store"]["computed_this_run"] == 0
    assert smoke["t_warm"] < 0.5 * smoke["t_cold"]
    for sid in SECTION_IDS:
        assert f'<section id="{sid}">' in smoke["html_warm"]
    stamped = json.loads((smoke["out"] / "paper" / "summary.json").read_text())
    assert stamped["provenance"]["report_cache"]["key"] == warm.status("paper").cache_key


def test_sections_subset_force_and_stale_key(smoke, monkeypatch):
    out = smoke["out"]
    calls = []

    def fake_run_paper(paper_config, folder, key):  # the real one takes ~40 s at smoke size
        calls.append(key)
        report._stamp(folder / "summary.json", key, 0.0)
        return 0.0

    monkeypatch.setattr(report, "_run_paper", fake_run_paper)
    cfg = ReportConfig.smoke_size(out, sections=("paper",), parallel=False)
    # start from a valid cache (independent of edits to the sources since the smoke run)
    report._stamp(out / "paper" / "summary.json", report._paper_key(cfg), 0.0)
    res = report.run(cfg)
    page = res.path.read_text()
    assert '<section id="reproduction">' in page and '<section id="sobol">' not in page
    assert res.status("paper").cached and not calls
    key = res.status("paper").cache_key
    # force re-runs a valid cache
    res = report.run(replace(cfg, force=("paper",)))
    assert not res.status("paper").cached and calls == [key]
    # a stamp that differs from the current key (edited model source, other config) re-runs
    summ = out / "paper" / "summary.json"
    d = json.loads(summ.read_text())
    d["provenance"]["report_cache"]["key"] = "stale"
    summ.write_text(json.dumps(d))
    res = report.run(cfg)
    assert not res.status("paper").cached and calls == [key, key]
    # and so does a missing figure
    (out / "paper" / "fold_vs_thickness.png").unlink()
    assert not report._cache_valid(out / "paper", report.PAPER_FILES, key)


def test_config_validation():
    with pytest.raises(ValueError, match="sections"):
        ReportConfig(sections=("paper", "nope"))
    with pytest.raises(ValueError, match="force"):
        ReportConfig(force=("everything",))
    with pytest.raises(ValueError, match="tuple"):
        ReportConfig(sections="paper")


@pytest.mark.browser
@pytest.mark.skipif(report.find_chromium() is None, reason="no Chromium installed")
def test_report_in_headless_chromium(smoke):
    page = smoke["out"] / "browser.html"  # the cold page (other tests rewrite report.html)
    page.write_text(smoke["html"])
    dom = report.chromium_dump_dom(page)
    body = re.search(r"<body[^>]*>", dom).group(0)
    n = len(_images(smoke["html"]))
    assert 'data-images-ok="true"' in body, body
    assert f'data-images-loaded="{n}"' in body and f'data-images-total="{n}"' in body
    assert dom.count("<table") == smoke["html"].count("<table")
    for sid in SECTION_IDS:
        assert f'id="{sid}"' in dom
    shot = report.chromium_screenshot(page, smoke["out"] / "browser.png")  # tmp dir only
    assert shot.read_bytes().startswith(PNG) and shot.stat().st_size > 10_000
