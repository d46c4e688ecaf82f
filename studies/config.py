"""Study configurations in TOML: load, validate, build the studies' frozen configs, run.

A study file (``studies/configs/*.toml``, read with the stdlib :mod:`tomllib`) has a
``[study]`` table whose ``kind`` selects the study and the other tables it accepts:

``[study]`` (every kind)
    ``kind`` (required): ``"uq_fold"``, ``"discrepancy"`` or ``"paper"``; ``seed`` (int >= 0);
    ``executor``: ``"local"`` (process pool, default), ``"local:<n>"``, ``"serial"`` or
    ``"dask:<scheduler address>"`` (not for ``paper``; from a file, ``foldq study`` asks for
    ``--allow-remote-executor``); ``store``: run-store SQLite file or
    ``false`` (not for ``paper``); ``out``: output folder or ``false`` (write nothing);
    ``progress`` (bool, progress bars).
``uq_fold``: ``[inputs]`` ``set = "printed" | "target"``; ``[design]`` ``n_mc``,
    ``saltelli_n``, ``saltelli_max_n``, ``saltelli_tol``, ``pce_runs``, ``pce_max_order``,
    ``band_values``, ``band_n``.
``discrepancy``: ``[data]`` ``measured`` (CSV), ``angle_sd`` (deg, or ``false`` to estimate);
    ``[candidates]`` ``mechanisms``, ``grid_points``; ``[analysis]`` ``n_perm``, ``n_boot``;
    ``[model]`` fixed fold-model parameters (``model.defaults()`` keys).
``paper``: ``[paper]`` the fields of :class:`studies.paper.PaperConfig` (read from the
    dataclass, e.g. ``smoke``, ``samples``, ``hinge_widths``, ``path_steps``,
    ``sweep_points``, ``solid3d``, ``solid3d_nz``), each checked against its default's type;
    its :class:`studies.calibrate.CalibrationConfig` fields as sub-tables
    (``[paper.calibration]``: ``names``, ``start``, ``lower``, ``upper``, ``xtol``,
    ``fixed`` as a table of model parameters).

Relative paths are resolved against the folder of the TOML file; keys left out take the
study's defaults. Every error is a :class:`ConfigError` (a ``ValueError``) with a one-line
message naming the file and the key, e.g.
``uq_fold.toml: study.seed: must be an integer >= 0, got 'abc'``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .paths import default_out

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent
CONFIG_DIR = Path(__file__).resolve().parent / "configs"
KINDS = ("uq_fold", "discrepancy", "paper")

#: Tables accepted by each kind, with their keys.
_STUDY_KEYS = ("kind", "seed", "executor", "store", "out", "progress")
_TABLES: dict[str, dict[str, tuple[str, ...]]] = {
    "uq_fold": {
        "study": _STUDY_KEYS,
        "inputs": ("set",),
        "design": ("n_mc", "saltelli_n", "saltelli_max_n", "saltelli_tol", "pce_runs",
                   "pce_max_order", "band_values", "band_n"),
    },
    "discrepancy": {
        "study": _STUDY_KEYS,
        "data": ("measured", "angle_sd"),
        "candidates": ("mechanisms", "grid_points"),
        "analysis": ("n_perm", "n_boot"),
        "model": (),  # free keys, checked against the fold model's parameters
    },
    "paper": {
        "study": ("kind", "seed", "out"),
        "paper": ("<fields of PaperConfig>",),  # replaced by _paper_keys() at validation
    },
}
_CALIBRATION_KEYS = ("names", "start", "lower", "upper", "xtol", "fixed")


class ConfigError(ValueError):
    """Invalid study configuration; the message is one line naming the file and key."""


@dataclass(frozen=True)
class StudySpec:
    """A validated study: its kind, the study's frozen config and how to run it.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    config : UQFoldConfig or DiscrepancyConfig or PaperConfig
        The study's config; ``executor`` holds ``None`` (local pool) or ``"serial"``, a Dask
        executor is opened by :func:`run` from ``executor``.
    executor : str
        ``"local"``, ``"serial"`` or ``"dask:<address>"``.
    out : Path or None
        Output folder (None: write nothing).
    source : str
        Where the spec came from (file name), for messages.
    """

    kind: str
    config: Any
    executor: str = "local"
    out: Path | None = None
    source: str = "<dict>"


@dataclass
class _Ctx:
    """Validation context: the file name, the folder for relative paths, key labels."""

    source: str
    base: Path
    labels: Mapping[str, str] = field(default_factory=dict)

    def name(self, key: str) -> str:
        cut = min((i for i in (key.find("["), key.find(":")) if i >= 0), default=len(key))
        return self.labels.get(key[:cut], key[:cut]) + key[cut:]

    def error(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {self.name(key)}: {msg}")


# ---------------------------------------------------------------------- scalar validators
def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _int(ctx: _Ctx, key: str, v: Any, lo: int = 0) -> int:
    if not _is_int(v) or v < lo:
        raise ctx.error(key, f"must be an integer >= {lo}, got {v!r}")
    return int(v)


def _float(ctx: _Ctx, key: str, v: Any, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False) -> float:
    ok = (_is_int(v) or isinstance(v, float)) and math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v <= hi
    if not ok:
        rng = ""
        if lo is not None:
            rng += f" {'>' if lo_open else '>='} {lo:g}"
        if hi is not None:
            rng += f"{' and' if lo is not None else ''} <= {hi:g}"
        raise ctx.error(key, f"must be a finite number{rng}, got {v!r}")
    return float(v)


def _bool(ctx: _Ctx, key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ctx.error(key, f"must be true or false, got {v!r}")
    return v


def _choice(ctx: _Ctx, key: str, v: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(v, str) or v not in allowed:
        raise ctx.error(key, f"must be one of {list(allowed)}, got {v!r}")
    return v


def _list(ctx: _Ctx, key: str, v: Any, item, min_len: int = 0) -> tuple:
    if not isinstance(v, list) or len(v) < min_len:
        raise ctx.error(key, f"must be a list of at least {min_len} value(s), got {v!r}")
    return tuple(item(ctx, f"{key}[{i}]", x) for i, x in enumerate(v))


def _path(ctx: _Ctx, key: str, v: Any) -> Path | None:
    """A path (relative to ``ctx.base``) or ``false`` for none."""
    if v is False:
        return None
    if not isinstance(v, str) or not v.strip():
        raise ctx.error(key, f"must be a path (string) or false, got {v!r}")
    p = Path(v).expanduser()
    return p if p.is_absolute() else (ctx.base / p).resolve()


def parse_executor(value: Any, key: str = "executor", source: str = "foldq") -> str:
    """Check an executor spec (:func:`foldq.uq.executors.parse_executor`): ``"local"``,
    ``"local:<n>"``, ``"serial"`` or ``"dask:<address>"``.

    Returns the canonical spec text (a dask address gets its ``tcp://`` scheme); raises
    :class:`ConfigError` naming ``key`` otherwise.
    """
    from foldq.uq.executors import parse_executor as parse

    ctx = _Ctx(source, ROOT)
    if not isinstance(value, str):
        raise ctx.error(key, "must be 'local', 'local:<n>', 'serial' or "
                             f"'dask:<scheduler address>', got {value!r}")
    try:
        return str(parse(value, key))
    except ValueError as exc:
        raise ctx.error(key, str(exc).removeprefix(f"{key}: ")) from None


def check_writable(path: Path | None, key: str, source: str = "foldq") -> None:
    """Fail early (ConfigError naming ``key``) if folder ``path`` cannot be created/written.

    Side-effect free: walks up to the first existing ancestor, which must be a writable
    folder (so a path under a regular file is rejected).
    """
    if path is None:
        return
    ctx = _Ctx(source, ROOT)
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ctx.error(key, f"{p} exists and is not a folder")
    anc = p
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ctx.error(key, f"cannot create {p}: {anc} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ctx.error(key, f"cannot write in {anc} (permission denied)")


@contextlib.contextmanager
def open_executor(spec: str) -> Iterator[Any]:
    """The executor object of a spec for :func:`uq.evaluate`, closed on exit.

    ``"local"`` gives None (a process pool per evaluation), ``"serial"`` and ``"local:<n>"``
    the spec itself, ``"dask:<address>"`` a ``distributed.Client`` (with a warning that the
    scheduler must be trusted), see :mod:`foldq.uq.executors`.
    """
    from foldq.uq import executors

    spec = parse_executor(spec)
    if not spec.startswith("dask:"):
        yield None if spec == "local" else spec
        return
    stack = contextlib.ExitStack()
    try:  # only the connection's errors are the config's (the study's own propagate)
        client = stack.enter_context(executors.open_executor(spec, "executor"))
    except ValueError as exc:
        raise ConfigError(" ".join(str(exc).split())) from exc
    with stack:
        yield client


# ---------------------------------------------------------------------- loading
def find_config(name: str | os.PathLike[str]) -> Path:
    """The config file ``name``: as given, else under ``studies/`` or ``studies/configs/``.

    ``foldq study uq_fold_smoke`` and ``foldq study configs/uq_fold_smoke.toml`` both find
    the bundled file.
    """
    p = Path(name).expanduser()
    candidates = [p]
    if not p.is_absolute():
        candidates += [ROOT / "studies" / p, CONFIG_DIR / p, CONFIG_DIR / p.name]
        if p.suffix != ".toml":
            candidates += [CONFIG_DIR / f"{p.name}.toml"]
    for c in candidates:
        if c.is_file():
            return c
    if p.exists():
        raise ConfigError(f"{name}: not a file")
    raise ConfigError(f"{name}: file not found (also looked in {CONFIG_DIR})")


def load(path: str | os.PathLike[str], overrides: Mapping[str, Any] | None = None,
         labels: Mapping[str, str] | None = None) -> StudySpec:
    """Read and validate a study TOML file.

    Parameters
    ----------
    path : path-like
        The TOML file (see :func:`find_config` for the lookup).
    overrides : mapping, optional
        Values replacing keys of the file, by dotted key (``{"study.out": "/tmp/x"}``);
        relative paths in them are taken as given (relative to the working directory).
    labels : mapping, optional
        Names used in messages instead of dotted keys (``{"study.out": "--out"}``).

    Returns
    -------
    StudySpec

    Raises
    ------
    ConfigError
        Missing file, malformed TOML (with the line), unknown table or key, wrong type or
        value: one line naming the file and the key.
    """
    p = find_config(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p.name}: cannot read: {exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p.name}: malformed TOML: {exc}") from exc
    except RecursionError:
        raise ConfigError(f"{p.name}: malformed TOML: arrays or tables nested too deeply "
                          "to read") from None
    data = _apply_overrides(data, overrides or {})
    return from_dict(data, base=p.parent, source=p.name, labels=labels)


def _apply_overrides(data: dict, overrides: Mapping[str, Any]) -> dict:
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for dotted, value in overrides.items():
        table, key = dotted.split(".", 1)
        if value is None:
            continue
        if isinstance(value, Path):
            value = str(value.resolve())
        data.setdefault(table, {})
        if not isinstance(data[table], dict):
            data[table] = {}
        data[table][key] = value
    return data


def from_dict(data: Mapping[str, Any], base: Path | None = None, source: str = "<dict>",
              labels: Mapping[str, str] | None = None) -> StudySpec:
    """Validate parsed TOML content (see the module docstring) into a :class:`StudySpec`."""
    ctx = _Ctx(source, Path(base) if base is not None else Path.cwd(), labels or {})
    study = data.get("study")
    if not isinstance(study, dict):
        raise ctx.error("study", "missing [study] table (with kind = "
                                 f"{' | '.join(repr(k) for k in KINDS)})")
    if "kind" not in study:
        raise ctx.error("study.kind", f"missing; must be one of {list(KINDS)}")
    kind = _choice(ctx, "study.kind", study["kind"], KINDS)
    tables = dict(_TABLES[kind])
    if kind == "paper":
        tables["paper"] = _paper_keys()
    for t, v in data.items():
        if t not in tables:
            raise ctx.error(t, f"unknown table for kind {kind!r}; allowed: {sorted(tables)}")
        if not isinstance(v, dict):
            raise ctx.error(t, f"must be a table, got {v!r}")
        if tables[t]:
            for k in v:
                if k not in tables[t]:
                    raise ctx.error(f"{t}.{k}", f"unknown key; allowed: {sorted(tables[t])}")
    return {"uq_fold": _uq_fold, "discrepancy": _discrepancy, "paper": _paper}[kind](
        ctx, {t: dict(data.get(t, {})) for t in tables}
    )


def _common(ctx: _Ctx, st: dict, default_out: Path | None) -> dict:
    out: dict[str, Any] = {}
    if "seed" in st:
        out["seed"] = _int(ctx, "study.seed", st["seed"])
    out["executor"] = (parse_executor(st["executor"], ctx.name("study.executor"), ctx.source)
                       if "executor" in st else "local")
    if "store" in st:
        out["store"] = _path(ctx, "study.store", st["store"])
    out["out"] = _path(ctx, "study.out", st["out"]) if "out" in st else default_out
    if "progress" in st:
        out["progress"] = _bool(ctx, "study.progress", st["progress"])
    return out


def _uq_fold(ctx: _Ctx, t: dict) -> StudySpec:
    from . import uq_fold

    c = _common(ctx, t["study"], uq_fold.RESULTS)
    kw: dict[str, Any] = {k: c[k] for k in ("seed", "store", "progress") if k in c}
    kw["out"] = c["out"]
    kw["executor"] = "serial" if c["executor"] == "serial" else None
    if "set" in t["inputs"]:
        kw["inputs"] = _choice(ctx, "inputs.set", t["inputs"]["set"], ("printed", "target"))
    d = t["design"]
    ints = {"n_mc": 2, "saltelli_n": 2, "saltelli_max_n": 2, "pce_runs": 2, "pce_max_order": 1,
            "band_n": 2}
    for k, lo in ints.items():
        if k in d:
            kw[k] = _int(ctx, f"design.{k}", d[k], lo)
    if "saltelli_tol" in d:
        kw["saltelli_tol"] = _float(ctx, "design.saltelli_tol", d["saltelli_tol"], 0.0,
                                    lo_open=True)
    if "band_values" in d:
        kw["band_values"] = _list(
            ctx, "design.band_values", d["band_values"],
            lambda c_, k_, x: _float(c_, k_, x, 0.0, lo_open=True), min_len=1)
    cfg = uq_fold.UQFoldConfig(**kw)
    # uq.pce fits order 1 (1 + 6 terms) only with oversampling x that many runs
    import inspect

    from foldq import uq

    over = inspect.signature(uq.pce).parameters["oversampling"].default
    need = math.ceil(over * 7)
    if cfg.pce_runs < need:
        raise ctx.error("design.pce_runs", f"must be >= {need} (a PCE of order 1 in 6 inputs "
                                           f"needs {over:g} x 7 runs), got {cfg.pce_runs}")
    return StudySpec("uq_fold", cfg, c["executor"], cfg.out, ctx.source)


def check_model_params(ctx: _Ctx, key: str, params: Mapping[str, Any]) -> None:
    """Validate fold-model keywords (names and values) without solving."""
    from foldq import model

    try:
        model.check_params(dict(params))
    except (ValueError, TypeError) as exc:
        raise ctx.error(key, str(exc)) from None


def _discrepancy(ctx: _Ctx, t: dict) -> StudySpec:
    from foldq.model.mechanisms import MECHANISMS
    from foldq.uq import discrepancy as disc

    from . import discrepancy

    c = _common(ctx, t["study"], discrepancy.RESULTS)
    kw: dict[str, Any] = {k: c[k] for k in ("seed", "store", "progress") if k in c}
    kw["out"] = c["out"]
    kw["executor"] = "serial" if c["executor"] == "serial" else None
    dt = t["data"]
    if "measured" in dt:
        kw["data"] = _path(ctx, "data.measured", dt["measured"])
        if kw["data"] is None:
            raise ctx.error("data.measured", "must be a CSV file, got false")
    data = kw.get("data", discrepancy.PAPER_DATA)
    if not Path(data).is_file():
        raise ctx.error("data.measured", f"file not found: {data}")
    try:
        df = disc.read_measurements(data)
    except ValueError as exc:
        raise ctx.error("data.measured", str(exc).replace("\n", " ")) from None
    if "angle_sd" in dt:
        kw["angle_sd"] = (None if dt["angle_sd"] is False else
                          _float(ctx, "data.angle_sd", dt["angle_sd"], 0.0, lo_open=True))
    ca = t["candidates"]
    if "mechanisms" in ca:
        kw["mechanisms"] = _list(
            ctx, "candidates.mechanisms", ca["mechanisms"],
            lambda c_, k_, x: _choice(c_, k_, x, tuple(MECHANISMS)), min_len=1)
    if "grid_points" in ca:
        kw["grid_points"] = _int(ctx, "candidates.grid_points", ca["grid_points"], 4)
    an = t["analysis"]
    for k in ("n_perm", "n_boot"):
        if k in an:
            kw[k] = _int(ctx, f"analysis.{k}", an[k], 1)
    fixed = t["model"]
    if fixed:
        check_model_params(ctx, "model", fixed)
        kw["model_fixed"] = dict(fixed)
    # every sample must be a valid model input
    for i, row in df.iterrows():
        s = {**kw.get("model_fixed", {}),
             **{k: float(row[k]) for k in discrepancy.SAMPLE_KEYS if k in df.columns}}
        check_model_params(
            ctx, f"data.measured: {Path(data).name}: data row {i + 1}, sample {row['sample']!r}",
            s)
    cfg = discrepancy.DiscrepancyConfig(**kw)
    return StudySpec("discrepancy", cfg, c["executor"], cfg.out, ctx.source)


def _paper_keys() -> tuple[str, ...]:
    import dataclasses

    from . import paper

    return tuple(f.name for f in dataclasses.fields(paper.PaperConfig) if f.name != "seed")


def _like(ctx: _Ctx, key: str, v: Any, default: Any) -> Any:
    """Validate ``v`` against the type of a default value (bool, int, float, tuples)."""
    if isinstance(default, bool):
        return _bool(ctx, key, v)
    if isinstance(default, int):
        return _int(ctx, key, v, 1)
    if isinstance(default, float):
        return _float(ctx, key, v, 0.0, lo_open=True)
    if isinstance(default, tuple):
        first = default[0] if default else 0.0
        return _list(ctx, key, v, lambda c_, k_, x: _like(c_, k_, x, first))
    if isinstance(default, str):
        if not isinstance(v, str):
            raise ctx.error(key, f"must be a string, got {v!r}")
        return v
    raise ctx.error(key, "cannot be set from a config file")


def _calibration(ctx: _Ctx, key: str, cal: Any, default: Any) -> Any:
    if not isinstance(cal, dict):
        raise ctx.error(key, f"must be a table, got {cal!r}")
    ckw: dict[str, Any] = {}
    for k, v in cal.items():
        if k not in _CALIBRATION_KEYS:
            raise ctx.error(f"{key}.{k}", f"unknown key; allowed: {sorted(_CALIBRATION_KEYS)}")
        if k == "fixed":
            if not isinstance(v, dict):
                raise ctx.error(f"{key}.fixed", f"must be a table of model parameters, got {v!r}")
            check_model_params(ctx, f"{key}.fixed", v)
            ckw[k] = tuple(v.items())
        elif k == "names":
            ckw[k] = _list(ctx, f"{key}.names", v, lambda c_, k_, x: _choice(
                c_, k_, x, ("hinge_width", "swelling_strain", "E_gel")), 1)
        elif k == "xtol":
            ckw[k] = _float(ctx, f"{key}.xtol", v, 0.0, lo_open=True)
        else:
            ckw[k] = _list(ctx, f"{key}.{k}", v, _float, 1)
    try:
        return replace(default, **ckw)
    except ValueError as exc:
        raise ctx.error(key, str(exc)) from None


def _paper(ctx: _Ctx, t: dict) -> StudySpec:
    from . import paper
    from .calibrate import CalibrationConfig

    c = _common(ctx, t["study"], default_out("paper"))
    kw: dict[str, Any] = {"seed": c["seed"]} if "seed" in c else {}
    defaults = paper.PaperConfig()
    for k, v in t["paper"].items():
        default = getattr(defaults, k)
        if isinstance(default, CalibrationConfig):
            kw[k] = _calibration(ctx, f"paper.{k}", v, default)
        else:
            kw[k] = _like(ctx, f"paper.{k}", v, default)
    try:
        cfg = paper.PaperConfig(**kw)
    except ValueError as exc:
        raise ctx.error("paper", str(exc)) from None
    return StudySpec("paper", cfg, "serial", c["out"], ctx.source)


# ---------------------------------------------------------------------- running
def _check_budget(spec: StudySpec, allow_large: bool, labels: Mapping[str, str] | None) -> None:
    from . import budget

    rows = None
    if spec.kind == "discrepancy":
        import pandas as pd

        with contextlib.suppress(Exception):  # unreadable data was refused at validation
            rows = len(pd.read_csv(spec.config.data))
    try:
        est = budget.check(spec.kind, spec.config, spec.executor, rows, allow_large,
                           spec.source, dict(labels or {}))
    except budget.BudgetError as exc:
        raise ConfigError(str(exc)) from None
    if est.runs:
        log.info("%s: %s", spec.source, est.text())


@dataclass(frozen=True)
class StudyOutcome:
    """What :func:`run` returns: the study's result object and its JSON summary."""

    kind: str
    result: Any
    summary: dict
    out: Path | None


def run(spec: StudySpec, progress: bool | None = None, allow_large: bool = False,
        labels: Mapping[str, str] | None = None) -> StudyOutcome:
    """Run a validated study (opening and closing its executor) and write its outputs.

    Parameters
    ----------
    spec : StudySpec
    progress : bool, optional
        Override the config's progress bars (``False`` for ``--quiet``).
    allow_large : bool
        Run a study estimated past :data:`studies.budget.MAX_HOURS` (``--yes``); hard caps
        on design sizes apply regardless (:mod:`studies.budget`).
    labels : mapping, optional
        Names of fields in messages (``{"candidates.grid_points": "--grid-points"}``).
    """
    check_writable(spec.out, "study.out", spec.source)
    _check_budget(spec, allow_large, labels)
    cfg = spec.config
    if progress is not None and hasattr(cfg, "progress"):
        cfg = replace(cfg, progress=progress)
    if spec.kind == "uq_fold":
        from . import uq_fold

        if cfg.store is not None:
            check_writable(Path(cfg.store).parent, "study.store", spec.source)
        with open_executor(spec.executor) as ex:
            if ex is None or isinstance(ex, str):
                res = uq_fold.run(replace(cfg, executor=ex))
            else:  # a client object: keep it out of the written config (asdict deep-copies)
                res = uq_fold.run(replace(cfg, executor=ex, out=None))
                res = replace(res, config=replace(cfg, executor=spec.executor))
                if cfg.out is not None:
                    uq_fold.write(res, Path(cfg.out))
        return StudyOutcome("uq_fold", res, res.summary(), cfg.out)
    if spec.kind == "discrepancy":
        from . import discrepancy

        if cfg.store is not None:
            check_writable(Path(cfg.store).parent, "study.store", spec.source)
        with open_executor(spec.executor) as ex:
            res = discrepancy.run(replace(cfg, executor=ex))
        return StudyOutcome("discrepancy", res, res.to_dict(), cfg.out)
    from . import paper

    res = paper.run(cfg)
    if spec.out is not None:
        paper.write(res, spec.out)
    return StudyOutcome("paper", res, res.to_dict(), spec.out)
