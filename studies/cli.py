"""The ``foldq`` command line.

Subcommands: ``angle`` (one fold angle), ``study`` (a study described by a TOML file, see
:mod:`studies.config`), ``diagnose`` (model discrepancy against a CSV of measured samples),
``report`` (every study and one HTML page) and ``bench`` (model speed).

Outputs go where the user asks (relative paths against the working directory); the defaults
are ``./foldq-results/`` and the run store ``./.foldq-runs/foldq.sqlite`` (:mod:`studies.paths`).

Exit status: 0 success, 1 failure (e.g. the FE solve did not converge, a study crashed),
2 bad input (command line, config file, data file, output folder). Errors are one line on
stderr, never a traceback. Results go to stdout (``--json``: exactly one JSON object);
progress bars and logs go to stderr (``--quiet`` silences the bars).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path
from typing import Any

from .paths import default_out, default_store

EXAMPLES = """examples:
  foldq angle --h-gel 0.6 --h-pdms 0.4
  foldq angle --h-gel 0.779 --h-pdms 0.473 --E-gel 11 --json
  foldq study uq_fold_smoke --quiet            # a bundled config (studies/configs/)
  foldq study studies/configs/uq_fold.toml --executor dask:tcp://10.0.0.5:8786
  foldq diagnose studies/data/paper_samples.csv --json
  foldq diagnose measured.csv --out my_campaign --mechanisms swelling_scale
  foldq report --quiet
  foldq bench --json

exit status: 0 success, 1 failure (e.g. solve did not converge), 2 bad input
"""


#: Keys of ``foldq diagnose --json`` that programs may rely on (more may be present).
DIAGNOSE_KEYS = ("n_samples", "baseline", "structure", "candidates", "cause",
                 "indistinguishable", "unexplained", "gain")


class BadInput(Exception):
    """Raised for invalid user input (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise BadInput(f"{self.prog}: {message}")


def _print_json(d: dict) -> None:
    from .io import dumps_json

    print(dumps_json(d, indent=None))


def _progress(args) -> bool:
    return not getattr(args, "quiet", False)


def _cli_path(value: str | None) -> Path | bool | None:
    """A command-line path (relative to the working directory); 'none' means no store."""
    if value is None:
        return None
    if value.lower() in ("none", "false", "off"):
        return False
    return Path(value).expanduser().resolve()


# ---------------------------------------------------------------------- commands
def _cmd_angle(args) -> int:
    from foldq import model

    if not args.verbose:  # the error line below says it all
        logging.getLogger("foldq.model").setLevel(logging.ERROR)
    params = model.params.from_namespace(args)
    t0 = time.perf_counter()
    try:
        res = model.FoldModel(warm=None).solve(**params)
    except ValueError as err:
        raise BadInput(str(err)) from None
    seconds = time.perf_counter() - t0
    if args.json:
        _print_json({"angle_deg": res.angle_deg, "newton_iterations": res.stats.iterations,
                     "seconds": seconds})
    else:
        print(f"fold angle {res.angle_deg:.2f} deg  "
              f"({res.stats.iterations} Newton iterations, {seconds:.3f} s)")
    return 0


_STUDY_LABELS = {"study.executor": "--executor", "study.store": "--store",
                 "study.out": "--out", "study.seed": "--seed"}


def _cmd_study(args) -> int:
    from . import config

    overrides: dict[str, Any] = {}
    if args.executor is not None:
        overrides["study.executor"] = config.parse_executor(args.executor, "--executor")
    if args.store is not None:
        overrides["study.store"] = _cli_path(args.store)
    if args.out is not None:
        overrides["study.out"] = _cli_path(args.out)
    if args.seed is not None:
        overrides["study.seed"] = args.seed
    labels = {k: v for k, v in _STUDY_LABELS.items() if k in overrides}
    spec = config.load(args.config, overrides=overrides, labels=labels)
    if (spec.executor.startswith("dask:") and args.executor is None
            and not args.allow_remote_executor):
        raise BadInput(f"{spec.source}: study.executor: {spec.executor!r} from the config file "
                       "sends work to a remote scheduler; confirm with --allow-remote-executor "
                       "or pass --executor")
    _check_outputs(spec, labels)
    _retry_failed(spec, args)
    outcome = config.run(spec, progress=False if args.quiet else None, allow_large=args.yes,
                         labels=labels)
    if args.json:
        _print_json({"kind": outcome.kind, "config": spec.source,
                     "out": None if outcome.out is None else str(outcome.out),
                     "summary": outcome.summary})
        return 0
    print(_study_text(outcome))
    return 0


def _check_outputs(spec, labels: dict) -> None:
    from foldq.uq.store import StoreError, check_store_file

    from . import config

    config.check_writable(spec.out, labels.get("study.out", "study.out"), spec.source)
    store = getattr(spec.config, "store", None)
    if store is not None:
        key = labels.get("study.store", "study.store")
        if Path(store).is_dir():
            raise config.ConfigError(f"{spec.source}: {key}: {store} is a folder, "
                                     "expected an SQLite file")
        config.check_writable(Path(store).parent, key, spec.source)
        try:  # before any solve: not SQLite, truncated, damaged or foreign -> exit 2
            check_store_file(store)
        except StoreError as exc:
            raise config.ConfigError(f"{spec.source}: {key}: {exc}") from None
        if Path(store).is_file() and not os.access(store, os.R_OK | os.W_OK):
            raise config.ConfigError(f"{spec.source}: {key}: {store}: run store is not "
                                     "readable and writable (permissions)")


def _retry_failed(spec, args) -> None:
    """``--retry-failed``: forget the store's failed records so the study recomputes them."""
    store = getattr(spec.config, "store", None)
    if not getattr(args, "retry_failed", False) or store is None or not Path(store).exists():
        return
    from foldq import uq

    with uq.SQLiteStore(store) as st:
        n = st.forget_failures()
    logging.getLogger("foldq.cli").info("--retry-failed: %d stored failure(s) of %s will be "
                                        "recomputed", n, store)


def _study_text(outcome) -> str:
    s = outcome.summary
    where = f"; wrote {outcome.out}" if outcome.out is not None else ""
    if outcome.kind == "uq_fold":
        f = s["failed"]
        cfg = outcome.result.config
        on_mc = s.get("pce_design") == "monte_carlo"  # the PCE's runs are the MC runs then
        n_failed = f["mc"] + f["saltelli"] + (0 if on_mc else f["pce"]) + sum(f["band"])
        n = (outcome.result.mc_eval.n + s["saltelli_runs"] + (0 if on_mc else s["pce_runs"])
             + len(cfg.band_values) * cfg.band_n)
        pce = (f"PCE on the {s['pce_runs']} Monte Carlo runs" if on_mc
               else f"PCE {s['pce_runs']} runs")
        ctl = ", PCE control variate" if s.get("saltelli_control") else ""
        lines = [f"uq_fold: {n} evaluations ({n_failed} failed) in {s['wall_s']:.1f} s{where}",
                 f"  Saltelli {s['saltelli_runs']} runs (stopped by {s['saltelli_stopped_by']}"
                 f"{ctl}), {pce}, order {s['pce_order']}, LOO error {s['pce_loo_error']:.3g}"]
        for name, d in s["indices"].items():
            lines.append(f"  {name:16s} S1 {d['saltelli_S1']:7.3f} +/- {d['saltelli_S1_ci']:.3f}"
                         f"  ST {d['saltelli_ST']:7.3f} +/- {d['saltelli_ST_ci']:.3f}"
                         f"  (PCE S1 {d['pce_S1']:.3f}, ST {d['pce_ST']:.3f})")
        return "\n".join(lines)
    if outcome.kind == "discrepancy":
        return f"{outcome.result.diagnosis.summary}\ndiscrepancy{where}"
    return f"paper{where}"


_DIAG_LABELS = {"data.measured": "MEASURED", "data.angle_sd": "--angle-sd",
                "candidates.mechanisms": "--mechanisms",
                "candidates.grid_points": "--grid-points", "analysis.n_perm": "--n-perm",
                "analysis.n_boot": "--n-boot", "study.seed": "--seed",
                "study.executor": "--executor", "study.store": "--store", "study.out": "--out"}


def _cmd_diagnose(args) -> int:
    from . import config

    measured = Path(args.measured).expanduser()
    if not measured.exists():
        raise BadInput(f"foldq diagnose: MEASURED: file not found: {args.measured}")
    if not measured.is_file():
        raise BadInput(f"foldq diagnose: MEASURED: not a file: {args.measured}")
    out = _cli_path(args.out)
    if out is None and not args.json:
        out = default_out(f"discrepancy_{measured.stem}")
    study: dict[str, Any] = {"kind": "discrepancy", "out": str(out) if out else False,
                             "progress": _progress(args)}
    if args.executor is not None:
        study["executor"] = args.executor
    if args.seed is not None:
        study["seed"] = args.seed
    if args.store is not None:
        st = _cli_path(args.store)
        study["store"] = str(st) if st else False
    data: dict[str, Any] = {"measured": str(measured.resolve())}
    if args.angle_sd is not None:
        if args.angle_sd == "estimate":
            data["angle_sd"] = False
        else:
            try:
                data["angle_sd"] = float(args.angle_sd)
            except ValueError:
                raise BadInput(f"foldq diagnose: --angle-sd: must be a number > 0 or 'estimate', "
                               f"got {args.angle_sd!r}") from None
    cand: dict[str, Any] = {}
    if args.mechanisms is not None:
        cand["mechanisms"] = [m.strip() for m in args.mechanisms.split(",") if m.strip()]
    if args.grid_points is not None:
        cand["grid_points"] = args.grid_points
    analysis = {k: getattr(args, k) for k in ("n_perm", "n_boot")
                if getattr(args, k) is not None}
    spec = config.from_dict(
        {"study": study, "data": data, "candidates": cand, "analysis": analysis},
        base=Path.cwd(), source="foldq diagnose", labels=_DIAG_LABELS)
    _check_outputs(spec, _DIAG_LABELS)
    _retry_failed(spec, args)
    outcome = config.run(spec, allow_large=args.yes, labels=_DIAG_LABELS)
    if args.json:
        _print_json(outcome.summary)
        return 0
    print(_study_text(outcome))
    return 0


def _cmd_bench(args) -> int:
    from . import bench_model

    out = _cli_path(args.out) if args.out else default_out("bench_model.json")
    r = bench_model.run(bench_model.BenchConfig(repeats=args.repeats, out=out or None))
    d = {k: v for k, v in r.to_dict().items() if not k.startswith("times")}
    if args.json:
        _print_json(d)
    else:
        print(f"cold solve {d['median_s_cold']:.3f} s ({d['newton_iterations_cold']} Newton "
              f"iterations), warm {d['median_s_warm']:.3f} s, {d['ndof']} DOFs, "
              f"factorisation {1e3 * d['factorization_s']:.2f} ms, "
              f"floor ratio {d['floor_ratio_cold']:.2f}")
    return 0


def _cmd_report(args) -> int:
    from . import report

    allowed = report.SECTIONS
    def _names(text, flag):
        names = tuple(x.strip() for x in text.split(",") if x.strip()) if text else ()
        bad = [x for x in names if x not in allowed]
        if bad:
            raise BadInput(f"{flag}: unknown section {bad[0]!r}; allowed {list(allowed)}")
        return names

    if args.sections is not None and not _names(args.sections, "--sections"):
        raise BadInput(f"--sections: empty; give one or more of {list(allowed)}, or leave the "
                       "flag out for all")
    sections = _names(args.sections, "--sections") or allowed
    force = allowed if args.force == "all" else _names(args.force, "--force")
    results = _cli_path(args.results) if args.results else default_out("")
    store = _cli_path(args.store) if args.store else default_store()
    if results is False:
        raise BadInput("--results: must be a folder")
    out = report.run(report.ReportConfig(results=results, store=store or None,
                                         sections=sections, force=force, quiet=args.quiet,
                                         screenshot=not args.no_screenshot))
    print(f"wrote {out}")
    return 0


# ---------------------------------------------------------------------- parser
def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {v}")
    return v


def _sub(sub, name: str, help_: str, epilog: str) -> argparse.ArgumentParser:
    p = sub.add_parser(name, help=help_, description=help_, epilog=epilog,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    # per-subcommand copies of the global flags (SUPPRESS keeps the global value if absent)
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="no progress bars")
    p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="log progress (INFO) on stderr")
    return p


_EXECUTOR_HELP = ("'local' (process pool, default), 'serial' or 'dask:<scheduler address>' "
                  "(e.g. dask:tcp://127.0.0.1:8786)")


def _safety_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--yes", action="store_true",
                   help="run a study estimated to take longer than the cost threshold "
                        "(see studies/budget.py)")
    p.add_argument("--retry-failed", action="store_true",
                   help="recompute evaluations stored as failures in the run store")


def build_parser() -> argparse.ArgumentParser:
    """The ``foldq`` argument parser (subcommands angle, study, diagnose, report, bench)."""
    p = _Parser(
        prog="foldq",
        description="Fold angle, uncertainty and model discrepancy of hydrogel/PDMS hinges.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log progress (INFO)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser,
                           metavar="{angle,study,diagnose,report,bench}")
    for add in (_add_angle, _add_study, _add_diagnose, _add_report, _add_bench):
        add(sub)
    return p


def _add_angle(sub) -> None:
    a = _sub(sub, "angle", "fold angle of one hinge (one FE solve, < 1 s)",
             "examples:\n  foldq angle --h-gel 0.6 --h-pdms 0.4\n"
             "  foldq angle --h-gel 0.779 --h-pdms 0.473 --E-gel 11 --variant overlap --json\n"
             "\nexit status: 0 ok, 1 solve did not converge, 2 bad parameter")
    from foldq.model import params as fold_params  # the flags come from the parameter table

    fold_params.add_arguments(a)
    a.add_argument("--json", action="store_true",
                   help="print one JSON object {angle_deg, newton_iterations, seconds}")
    a.set_defaults(func=_cmd_angle)


def _add_study(sub) -> None:
    s = _sub(sub, "study", "run a study described by a TOML file (kind uq_fold, "
                           "discrepancy or paper)",
             "CONFIG is a path, or the name of a bundled file in studies/configs/\n"
             "(uq_fold, uq_fold_smoke, discrepancy_paper, paper). The file's schema is in\n"
             "the docstring of studies/config.py. With a run store, a killed study resumes\n"
             "where it stopped: rerun the same command.\n\n"
             "examples:\n  foldq study uq_fold_smoke --quiet\n"
             "  foldq study studies/configs/uq_fold.toml --executor serial --json\n"
             "  foldq study my_study.toml --out /tmp/uq --store /tmp/uq/runs.sqlite\n"
             "  foldq study uq_fold --executor dask:tcp://10.0.0.5:8786\n"
             "\nexit status: 0 ok, 1 study failed, 2 bad config / option / output folder")
    s.add_argument("config", metavar="CONFIG", help="study TOML file")
    s.add_argument("--executor", help=f"override study.executor: {_EXECUTOR_HELP}")
    s.add_argument("--store", help="override study.store: SQLite run store, or 'none'")
    s.add_argument("--out", help="override study.out: output folder, or 'none'")
    s.add_argument("--seed", type=_seed, help="override study.seed")
    s.add_argument("--json", action="store_true",
                   help="print one JSON object {kind, config, out, summary}")
    _safety_flags(s)
    s.add_argument("--allow-remote-executor", action="store_true",
                   help="accept a dask executor address given in the config file")
    s.set_defaults(func=_cmd_study)


def _add_diagnose(sub) -> None:
    d = _sub(sub, "diagnose", "model discrepancy of the fold model against measured angles",
             "MEASURED is a CSV with columns sample, h_gel, h_pdms (mm), angle_deg and\n"
             "optionally angle_sd, hinge_width, theta1_deg, theta2_deg and numeric covariates.\n"
             "Runs the FE model per sample and mechanism (about 1-2 min for 24 samples).\n"
             "Without --json writes summary.json, summary.txt, tables and plots to --out\n"
             "(default ./foldq-results/discrepancy_<csv stem>/); --json prints one JSON object\n"
             "with "
             f"at least the keys {', '.join(DIAGNOSE_KEYS)}.\n\n"
             "examples:\n  foldq diagnose studies/data/paper_samples.csv\n"
             "  foldq diagnose measured.csv --json > diagnosis.json\n"
             "  foldq diagnose measured.csv --mechanisms swelling_scale,hinge_spread "
             "--grid-points 5 --out /tmp/d\n"
             "\nexit status: 0 ok, 1 failure, 2 bad CSV / option / output folder")
    d.add_argument("measured", metavar="MEASURED", help="CSV of measured samples")
    d.add_argument("--json", action="store_true", help="print the diagnosis as one JSON object")
    d.add_argument("--out", help="output folder (default ./foldq-results/discrepancy_<stem>/)")
    d.add_argument("--mechanisms", help="comma-separated candidate mechanisms (default all)")
    d.add_argument("--grid-points", type=int, help="FE solves per sample and mechanism "
                                                   "(>= 4, default 9)")
    d.add_argument("--angle-sd", help="measurement sd in deg when the CSV has no angle_sd "
                                      "column (default 1.5), or 'estimate'")
    d.add_argument("--n-perm", type=int, help="permutations of the structure tests")
    d.add_argument("--n-boot", type=int, help="bootstrap resamples")
    d.add_argument("--seed", type=_seed, help="seed of the permutations and bootstraps")
    d.add_argument("--executor", help=_EXECUTOR_HELP)
    d.add_argument("--store", help="SQLite run store (default none)")
    _safety_flags(d)
    d.set_defaults(func=_cmd_diagnose)


def _add_report(sub) -> None:
    r = _sub(sub, "report", "run every study and write report.html (default into "
                            "./foldq-results/)",
             "examples:\n  foldq report --quiet\n  foldq report --force paper,discrepancy"
             "\n  foldq report --sections uq,bench --no-screenshot")
    r.add_argument("--sections", default=None,
                   help="comma-separated sections to run (default: all)")
    r.add_argument("--force", default=None,
                   help="comma-separated sections whose cached results are recomputed, or 'all'")
    r.add_argument("--no-screenshot", action="store_true",
                   help="do not save report.png with headless Chromium")
    r.add_argument("--results", help="output folder (default ./foldq-results)")
    r.add_argument("--store", help="run store (default ./.foldq-runs/foldq.sqlite), or 'none'")
    r.set_defaults(func=_cmd_report)


def _add_bench(sub) -> None:
    b = _sub(sub, "bench", "model speed benchmark (writes ./foldq-results/bench_model.json)",
             "examples:\n  foldq bench\n  foldq bench --repeats 3 --json")
    b.add_argument("--repeats", type=_positive_int, default=7, help="timed runs of each kind")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--out", help="JSON file (default ./foldq-results/bench_model.json), or 'none'")
    b.set_defaults(func=_cmd_bench)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``foldq`` console script; returns the exit status.

    Exit statuses, signals and warnings: see :mod:`studies.guard`.
    """
    from . import guard

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except BadInput as err:
        print(f"error: {_one_line(err)}", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    return guard.run_command(args.func, args)


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


if __name__ == "__main__":
    sys.exit(main())
