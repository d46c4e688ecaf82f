"""The report at smoke size: every section rendered from result objects, the reader's
summary, caveats, input table, MC summary, figures, the result cache, Chromium."""

from __future__ import annotations

import base64
import html
import json
import re
import time
import warnings
from dataclasses import replace

import pytest
from foldq.studies import report
from foldq.studies.report import ReportConfig, cache

SECTION_IDS = ("summary", "reproduction", "bar", "fold-figures", "uq-inputs", "mc", "band",
               "sobol", "pce", "discrepancy", "speed", "provenance")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The smoke report run twice into one folder: cold, then warm (cache and store)."""
    out = tmp_path_factory.mktemp("report")
    cfg = ReportConfig.smoke_size(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        t0 = time.perf_counter()
        cold = report.run(cfg)
        t_cold = time.perf_counter() - t0
        html_cold = cold.path.read_text()
        warm = report.run(cfg)
        t_warm = time.perf_counter() - t0 - t_cold
    return {"out": out, "cfg": cfg, "cold": cold, "warm": warm, "t_cold": t_cold,
            "t_warm": t_warm, "html": html_cold, "html_warm": warm.path.read_text()}


def _images(page: str) -> list[str]:
    return re.findall(r"<img\b[^>]*>", page)


def _section(page: str, sid: str) -> str:
    return re.search(rf'<section id="{sid}">.*?</section>', page, re.S).group(0)


def _text(fragment: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", " ", fragment))


def test_every_section_table_and_figure(smoke):
    page = smoke["html"]
    assert page.startswith("<!doctype html>") and page.rstrip().endswith("</html>")
    for sid in SECTION_IDS:
        assert f'<section id="{sid}">' in page, sid
    assert 'class="error"' not in page
    assert not re.search(r'(src|href)="(https?:|file:|//)', page)
    # the summary comes first and says what the model predicts and which inputs matter
    assert page.index('id="summary"') < page.index('id="reproduction"')
    summ = _text(_section(page, "summary"))
    assert "predicts a fold angle of" in summ and "Inputs that matter most" in summ
    assert "reproduction bar" in summ and "RMSE" in summ and "Caveats" in summ
    # human labels, no internal keys
    repro = _text(_section(page, "reproduction"))
    assert "sample 2: fold angle, avg E (22 kPa) (deg)" in repro
    for internal in ("error_min[1]", "free_swelling[secant]", "drop_last", "sample2_theta_avg"):
        assert internal not in repro, internal
    assert not re.search(r">-0<", page)
    # one plain sentence under every table
    for sid in ("reproduction", "bar", "uq-inputs", "mc", "band", "sobol", "pce",
                "discrepancy", "speed"):
        assert 'class="caption"' in _section(page, sid) or "<figcaption>" in _section(page, sid)
    # every figure is a decodable PNG data URI
    for sid in ("fold-figures", "band", "sobol", "discrepancy"):
        assert _images(_section(page, sid)), f"no figure in section {sid}"
    for tag in _images(page):
        m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', tag)
        assert m and base64.b64decode(m.group(1)).startswith(PNG)
    # provenance
    prov = smoke["cold"].provenance
    assert prov["code_version"] and prov["packages"]["numpy"] and prov["model_id"]
    assert set(prov["seeds"]) >= {"paper", "uq", "discrepancy"}
    assert prov["run_store"]["n_ok"] > 0 and prov["wall_s"] > 0
    assert smoke["cold"].screenshot is None and not (smoke["out"] / "report.png").exists()


def test_input_table_and_mc_summary_match_the_result(smoke):
    page = smoke["html"]
    inputs = _text(_section(page, "uq-inputs"))
    for name in ("h_gel", "h_pdms", "E_gel", "E_pdms", "nu_gel", "swelling_strain"):
        assert name in inputs
    assert "truncnormal(" in inputs and "fitted to (0.923, 0.779" in inputs
    mc = _text(_section(page, "mc"))
    assert "mean" in mc and "standard deviation" in mc and "95 % quantile" in mc
    shown = json.loads((smoke["out"] / "uq" / "summary.json").read_text())["mc"]
    assert f"{shown['mean'][0]:.4g}" in mc  # the table shows the study's own numbers


def test_caveats_beside_the_verdict(smoke):
    disc = _text(_section(smoke["html"], "discrepancy"))
    assert "Verdict:" in disc and "How strong is this?" in disc
    assert "Based on 5 samples." in disc
    assert "4 of the 5 experimental angles are reconstructed" in disc
    assert "hypothesis to test" in disc


def test_verdict_names_the_indistinguishable_candidates():
    from foldq.studies.report.discrepancy_section import verdict_text

    d = {"cause": "pdms_swelling", "indistinguishable": ["gel_modulus_scale"],
         "candidates": [{"name": "pdms_swelling", "params": {"eps_pdms": -0.0249}}]}
    text = verdict_text(d)
    assert "pdms_swelling (eps_pdms = -0.0249)" in text
    assert "cannot tell it apart from gel_modulus_scale" in text
    assert "cannot tell" not in verdict_text({**d, "indistinguishable": []})


def test_warm_rerun_reuses_the_cache_and_keeps_the_cold_time(smoke):
    cold, warm = smoke["cold"], smoke["warm"]
    assert not any(s.cached for s in cold.sections)
    if any(warm.status(s).cache_key != cold.status(s).cache_key
           for s in ("paper", "discrepancy")):
        pytest.skip("model or study sources were edited while the test ran (keys changed)")
    assert warm.status("paper").cached and warm.status("discrepancy").cached
    assert warm.provenance["studies"]["uq"]["store"]["computed_this_run"] == 0
    assert smoke["t_warm"] < 0.5 * smoke["t_cold"]
    timing = json.loads((smoke["out"] / "report_timing.json").read_text())
    assert timing["cold"]["wall_s"] == pytest.approx(cold.wall_s)
    assert timing["warm"]["wall_s"] == pytest.approx(warm.wall_s)
    assert len(timing["cold"]["load_average"]) == 6
    assert "cold run (empty store and cache)" in smoke["html_warm"]
    # the warm page renders the same numbers from the cached result objects
    for sid in ("reproduction", "bar", "discrepancy"):
        assert _section(smoke["html_warm"], sid) == _section(smoke["html"], sid), sid


def test_cache_key_follows_model_identity_config_and_data(smoke, tmp_path, monkeypatch):
    from foldq.studies import provenance
    from foldq.studies.report import runner

    cfg = smoke["cfg"]
    pc = runner.paper_config(cfg)
    k = cache.key("paper", pc)
    assert k == cache.key("paper", pc)
    assert k != cache.key("paper", replace(pc, sweep_points=4))
    dcfg = runner.discrepancy_config(cfg)
    assert cache.key("discrepancy", dcfg) == cache.key("discrepancy", replace(dcfg, store=None))
    assert cache.key("discrepancy", dcfg) != cache.key("discrepancy", replace(dcfg, seed=1))
    # the same model identity as the run store: an edited model file changes both
    monkeypatch.setattr(provenance, "model_store_id", lambda tag="": "other+000")
    monkeypatch.setattr(cache, "model_store_id", lambda tag="": "other+000")
    assert cache.key("paper", pc) != k
    cache.save(tmp_path, "paper", k, {"x": 1})
    assert cache.load(tmp_path, "paper", k) == {"x": 1}
    assert cache.load(tmp_path, "paper", "stale") is None


def test_sections_subset_and_force(smoke, monkeypatch):
    from foldq.studies.report import runner

    calls = []
    real = runner._run_paper

    def counting(pc):
        calls.append(pc)
        return real(pc)

    monkeypatch.setattr(runner, "_run_paper", counting)
    cfg = replace(smoke["cfg"], sections=("paper",), parallel=False)
    res = report.run(cfg)
    page = res.path.read_text()
    assert '<section id="reproduction">' in page and '<section id="sobol">' not in page
    if res.status("paper").cached:
        assert not calls
        res = report.run(replace(cfg, force=("paper",)))
    assert not res.status("paper").cached and len(calls) == 1


def test_config_validation():
    with pytest.raises(ValueError, match="sections"):
        ReportConfig(sections=("paper", "nope"))
    with pytest.raises(ValueError, match="force"):
        ReportConfig(force=("everything",))
    with pytest.raises(ValueError, match="tuple"):
        ReportConfig(sections="paper")


def test_default_output_is_under_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = ReportConfig()
    assert cfg.results == tmp_path / "foldq-results"
    assert cfg.store == tmp_path / ".foldq-runs" / "foldq.sqlite"
    assert cfg.cache_dir == tmp_path / ".foldq-runs" / "report-cache"


@pytest.mark.browser
@pytest.mark.skipif(report.find_chromium() is None, reason="no Chromium installed")
def test_report_in_headless_chromium(smoke):
    """What a reader sees: caveat text, the input table, the MC summary, every image."""
    page = smoke["out"] / "browser.html"
    page.write_text(smoke["html"])
    dom = report.chromium_dump_dom(page)
    body = re.search(r"<body[^>]*>", dom).group(0)
    n = len(_images(smoke["html"]))
    assert 'data-images-ok="true"' in body, body
    assert f'data-images-loaded="{n}"' in body and f'data-images-total="{n}"' in body
    assert dom.count("<table") == smoke["html"].count("<table")
    text = _text(dom)
    assert "How strong is this?" in text and "reconstructed from the paper's Table 2" in text
    inputs = _text(re.search(r'<section id="uq-inputs">.*?</section>', dom, re.S).group(0))
    assert "distribution" in inputs and "E_gel" in inputs and "kPa" in inputs
    mc = _text(re.search(r'<section id="mc">.*?</section>', dom, re.S).group(0))
    assert "standard deviation" in mc and "5 % quantile" in mc and "95 % CI" in mc
    shot = report.chromium_screenshot(page, smoke["out"] / "browser.png")
    assert shot.read_bytes().startswith(PNG) and shot.stat().st_size > 10_000
