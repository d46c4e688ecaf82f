"""The foldq command line: output contract, exit status and one-line errors."""

import json
from pathlib import Path

import pytest
from conftest import tiny_uq_fold_toml
from foldq.studies.cli import main


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_angle_json_contract(capsys):
    rc, out, err = run(capsys, "angle", "--h-gel", "0.6", "--h-pdms", "0.4", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert set(d) == {"angle_deg", "newton_iterations", "seconds"}
    assert d["newton_iterations"] > 0
    from foldq import model

    assert d["angle_deg"] == pytest.approx(model.fold_angle(h_gel=0.6, h_pdms=0.4), abs=1e-6)


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--h-gel", "-0.1"], "h_gel"),
        (["--h-gel", "0"], "h_gel"),
        (["--h-pdms", "nan"], "h_pdms"),
        (["--E-gel", "0"], "E_gel"),
        (["--E-pdms", "-5"], "E_pdms"),
        (["--nu-gel", "0.5"], "nu_gel"),
        (["--nu-pdms", "0.7"], "nu_pdms"),
        (["--hinge-width", "19.5"], "hinge_width"),
        (["--h-pdms", "0.9", "--panel", "fixed"], "h_pdms"),
        (["--h-gel", "abc"], "--h-gel"),
        (["--swelling-strain", "inf"], "swelling_strain"),
        (["--bogus", "1"], "--bogus"),
    ],
)
def test_bad_input_one_line_exit_2(capsys, argv, field):
    rc, out, err = run(capsys, "angle", *argv)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]
    assert "Traceback" not in err


def test_unknown_command_exit_2(capsys):
    rc, _, err = run(capsys, "frobnicate")
    assert rc == 2 and len(err.strip().splitlines()) == 1


# --------------------------------------------------------------------------- help
@pytest.mark.parametrize("command", ["angle", "study", "diagnose", "report", "bench"])
def test_help_of_every_subcommand_has_examples(capsys, command):
    rc, out, _ = run(capsys, command, "--help")
    assert rc == 0
    assert "example" in out and f"foldq {command}" in out


def test_top_level_help_lists_subcommands_and_exit_status(capsys):
    rc, out, _ = run(capsys, "--help")
    assert rc == 0
    for command in ("angle", "study", "diagnose", "report", "bench", "exit status"):
        assert command in out


def test_quiet_is_global_or_per_subcommand():
    from foldq.studies.cli import build_parser

    p = build_parser()
    assert p.parse_args(["--quiet", "report"]).quiet is True
    assert p.parse_args(["report", "--quiet"]).quiet is True
    assert p.parse_args(["report"]).quiet is False
    assert p.parse_args(["-q", "study", "x.toml"]).quiet is True


# --------------------------------------------------------------------------- configs
def test_bundled_configs_load_into_the_study_configs():
    from foldq.studies import config, discrepancy, paper, uq_fold

    assert config.load("uq_fold").config == uq_fold.UQFoldConfig()
    smoke = config.load("configs/uq_fold_smoke.toml")
    assert smoke.executor == "serial"
    assert smoke.config.n_mc == 16 and smoke.config.band_values == (0.5, 0.7)
    d = config.load("discrepancy_paper.toml")
    assert d.kind == "discrepancy"
    assert d.config.mechanisms == discrepancy.DiscrepancyConfig().mechanisms
    assert d.config.data == discrepancy.PAPER_DATA
    assert config.load("paper").config == paper.PaperConfig()


def test_config_error_names_the_key(tmp_path):
    from foldq.studies import config

    (tmp_path / "s.toml").write_text('[study]\nkind = "uq_fold"\nseed = "abc"\n')
    with pytest.raises(config.ConfigError,
                       match=r"s\.toml: study\.seed: must be an integer >= 0, got 'abc'"):
        config.load(tmp_path / "s.toml")


TINY = tiny_uq_fold_toml("out")


def _numbers(summary: dict) -> dict:
    """The study's numbers (no timings, no store counts)."""
    return {k: v for k, v in summary.items() if k not in ("wall_s", "store")}


def test_study_on_a_dask_cluster_then_serial_from_the_store(capsys, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.chdir(tmp_path)  # the config's relative out / store are under the cwd
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rc, out, err = run(capsys, "study", str(cfg), "--json", "--quiet",
                           "--executor", f"dask:{cluster.scheduler_address}")
    assert rc == 0, err
    first = json.loads(out)
    assert set(first) == {"kind", "config", "out", "summary"}
    assert first["kind"] == "uq_fold" and first["out"] == str(tmp_path / "out")
    s = first["summary"]
    assert s["saltelli_runs"] == 4 * 8 and s["pce_runs"] == 11
    assert s["failed"] == {"mc": 0, "saltelli": 0, "pce": 0, "band": [0]}
    written = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert written["provenance"]["config"]["executor"].startswith("dask:")
    # same study, serial executor: everything comes from the store, same numbers
    rc, out, err = run(capsys, "study", str(cfg), "--json", "--executor", "serial")
    assert rc == 0, err
    again = json.loads(out)["summary"]
    assert again["store"]["computed_this_run"] == 0
    assert again["store"]["n_ok"] == s["store"]["n_ok"] == 4 + 32 + 11 + 2
    assert _numbers(again) == _numbers(s)
    # readable output
    rc, out, err = run(capsys, "study", str(cfg), "--executor", "serial")
    assert rc == 0, err
    assert out.startswith("uq_fold: 49 evaluations (0 failed) in ")
    assert f"wrote {tmp_path / 'out'}" in out and "swelling_strain" in out


# --------------------------------------------------------------------------- diagnose
def test_diagnose_json_contract_and_written_summary(capsys, tmp_path):
    csv = tmp_path / "tiny.csv"
    csv.write_text("sample,h_gel,h_pdms,angle_deg\n1,0.923,0.492,52.4\n2,0.779,0.473,48.1\n"
                   "3,0.586,0.369,64.0\n")
    common = ["--mechanisms", "swelling_scale", "--grid-points", "4", "--n-perm", "99",
              "--n-boot", "20", "--executor", "serial", "--store", str(tmp_path / "r.sqlite"),
              "--quiet"]
    rc, out, err = run(capsys, "diagnose", str(csv), "--json", *common)
    assert rc == 0, err
    d = json.loads(out)  # strict JSON: NaN would not parse with allow_nan=False output
    from foldq.studies.cli import DIAGNOSE_KEYS

    assert set(DIAGNOSE_KEYS) <= set(d)
    assert d["n_samples"] == 3
    assert [c["name"] for c in d["candidates"]] == ["swelling_scale"]
    assert not (tmp_path / "out").exists()  # --json alone writes nothing
    # readable summary + files (FE results now come from the store)
    rc, out, err = run(capsys, "diagnose", str(csv), "--out", str(tmp_path / "out"), *common)
    assert rc == 0, err
    assert "wrote" in out and str(tmp_path / "out") in out
    for name in ("summary.json", "summary.txt", "candidates.csv", "baseline.csv"):
        assert (tmp_path / "out" / name).exists(), name
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["n_samples"] == 3


def test_diagnose_run_from_another_folder_writes_there(capsys, tmp_path, monkeypatch):
    """No --out: ./foldq-results/discrepancy_<stem>/ under the working directory, and a
    relative CSV path is read from the working directory."""
    work = tmp_path / "elsewhere"
    work.mkdir()
    (work / "mine.csv").write_text("sample,h_gel,h_pdms,angle_deg\n1,0.923,0.492,52.4\n"
                                   "2,0.779,0.473,48.1\n3,0.586,0.369,64.0\n")
    monkeypatch.chdir(work)
    rc, out, err = run(capsys, "diagnose", "mine.csv", "--mechanisms", "swelling_scale",
                       "--grid-points", "4", "--n-perm", "99", "--n-boot", "20",
                       "--executor", "serial", "--quiet")
    assert rc == 0, err
    where = work / "foldq-results" / "discrepancy_mine"
    assert (where / "summary.json").is_file()
    assert str(where) in out
    assert sorted(p.name for p in work.iterdir()) == ["foldq-results", "mine.csv"]


def test_bundled_configs_write_under_the_working_directory(tmp_path, monkeypatch):
    from foldq.studies import config

    monkeypatch.chdir(tmp_path)
    for name in ("uq_fold", "uq_fold_smoke", "paper", "discrepancy_paper"):
        spec = config.load(name)
        assert spec.out is not None and spec.out.is_relative_to(tmp_path), name
        store = getattr(spec.config, "store", None)
        assert store is None or Path(store).is_relative_to(tmp_path), name
