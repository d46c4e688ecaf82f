"""Study configurations in TOML: load, validate, build the studies' frozen configs, run.

A study file (``studies/configs/*.toml``, read with the stdlib :mod:`tomllib`) has a
``[study]`` table whose ``kind`` selects the study and the other tables it accepts. The keys
of every table and their types are **generated from the study's config dataclass** (field
names, type hints and ``metadata`` bounds); a value the dataclass rejects is reported with
its key.

``[study]`` (every kind)
    ``kind`` (required): ``"uq_fold"``, ``"discrepancy"`` or ``"paper"``; ``seed`` (int >= 0);
    ``executor``: ``"local"`` (process pool, default), ``"local:<n>"``, ``"serial"`` or
    ``"dask:<scheduler address>"`` (not for ``paper``; from a file, ``foldq study`` asks for
    ``--allow-remote-executor``); ``store``: run-store SQLite file or
    ``false`` (not for ``paper``); ``out``: output folder or ``false`` (write nothing);
    ``progress`` (bool).
``uq_fold``
    ``[inputs.<name>]`` one table per uncertain input: ``kind`` (``normal``,
    ``truncnormal``, ``uniform``, ``lognormal``, ``fitted``) and that distribution's
    parameters (``mean``, ``sd``, ``low``, ``high``, ``values``, ``method``), optional
    ``units``; or ``[inputs] set = "printed" | "target"`` for a bundled set (tables then
    replace single inputs). ``[correlation] pairs = [["h_gel", "h_pdms", 0.5], ...]``.
    ``[design]``: the size fields of :class:`studies.uq_fold.UQFoldConfig`.
``discrepancy``
    ``[data]`` ``measured`` (CSV), ``angle_sd`` (deg, or ``false`` to estimate);
    ``[candidates]`` ``mechanisms``, ``grid_points``; ``[analysis]`` ``n_perm``, ``n_boot``;
    ``[model]`` fixed fold-model parameters (``model.defaults()`` keys).
``paper``
    ``[paper]`` the fields of :class:`studies.paper.PaperConfig`, its
    :class:`studies.calibrate.CalibrationConfig` fields as sub-tables
    (``[paper.calibration]``).

Relative paths (in the file and on the command line) are taken relative to the **working
directory**; without ``out`` / ``store`` the study writes to ``./foldq-results/<kind>/`` and
``./.foldq-runs/foldq.sqlite`` (:mod:`studies.paths`). Every error is a
:class:`ConfigError` (a ``ValueError``) with a one-line message naming the file and the key,
e.g. ``uq_fold.toml: study.seed: must be an integer >= 0, got 'abc'``.
"""

from __future__ import annotations

import logging
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .config_fields import ConfigError, Ctx, convert, fields_of
from .paths import CONFIG_DIR, default_out, resolve
from .runtime import check_writable, open_executor, parse_executor

__all__ = ["ConfigError", "StudySpec", "StudyOutcome", "KINDS", "load", "from_dict", "run",
           "find_config", "parse_executor", "open_executor", "check_writable"]

log = logging.getLogger(__name__)

KINDS = ("uq_fold", "discrepancy", "paper")
_STUDY = ("kind", "seed", "executor", "store", "out", "progress")
#: TOML key -> DiscrepancyConfig field, per table.
_DISC_TABLES = {"data": {"measured": "data", "angle_sd": "angle_sd"},
                "candidates": {"mechanisms": "mechanisms", "grid_points": "grid_points"},
                "analysis": {"n_perm": "n_perm", "n_boot": "n_boot"}}


@dataclass(frozen=True)
class StudySpec:
    """A validated study: its kind, the study's frozen config and where it writes.

    Attributes
    ----------
    kind : str
    config : UQFoldConfig or DiscrepancyConfig or PaperConfig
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


# ---------------------------------------------------------------------- loading
def find_config(name: str | Path) -> Path:
    """The config file ``name``: as given, else a bundled one in ``studies/configs/``.

    ``foldq study uq_fold_smoke`` and ``foldq study configs/uq_fold_smoke.toml`` both find the
    bundled file.
    """
    p = Path(name).expanduser()
    candidates = [p]
    if not p.is_absolute():
        candidates += [CONFIG_DIR / p.name]
        if p.suffix != ".toml":
            candidates += [CONFIG_DIR / f"{p.name}.toml"]
    for c in candidates:
        if c.is_file():
            return c
    if p.exists():
        raise ConfigError(f"{name}: not a file")
    raise ConfigError(f"{name}: file not found (also looked in {CONFIG_DIR})")


def load(path: str | Path, overrides: Mapping[str, Any] | None = None,
         labels: Mapping[str, str] | None = None) -> StudySpec:
    """Read and validate a study TOML file.

    Parameters
    ----------
    path : path-like
        The TOML file (see :func:`find_config`).
    overrides : mapping, optional
        Values replacing keys of the file, by dotted key (``{"study.out": "/tmp/x"}``).
    labels : mapping, optional
        Names used in messages instead of dotted keys (``{"study.out": "--out"}``).

    Raises
    ------
    ConfigError
        Missing file, malformed TOML (with the line), unknown table or key, wrong type or
        value: one line naming the file and the key.
    """
    p = find_config(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p.name}: cannot read: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p.name}: malformed TOML: {exc}") from exc
    except RecursionError:
        raise ConfigError(f"{p.name}: malformed TOML: arrays or tables nested too deeply "
                          "to read") from None
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for dotted, value in (overrides or {}).items():
        table, key = dotted.split(".", 1)
        if value is None:
            continue
        if not isinstance(data.get(table), dict):
            data[table] = {}
        data[table][key] = str(value.resolve()) if isinstance(value, Path) else value
    return from_dict(data, source=p.name, labels=labels)


def from_dict(data: Mapping[str, Any], base: Path | None = None, source: str = "<dict>",
              labels: Mapping[str, str] | None = None) -> StudySpec:
    """Validate parsed TOML content into a :class:`StudySpec` (relative paths against
    ``base``, default the working directory)."""
    ctx = Ctx(source, Path(base) if base is not None else Path.cwd(), labels or {})
    study = data.get("study")
    if not isinstance(study, dict):
        raise ctx.error("study", "missing [study] table (with kind = "
                                 f"{' | '.join(repr(k) for k in KINDS)})")
    if "kind" not in study:
        raise ctx.error("study.kind", f"missing; must be one of {list(KINDS)}")
    kind = study["kind"]
    if kind not in KINDS:
        raise ctx.error("study.kind", f"must be one of {list(KINDS)}, got {kind!r}")
    allowed = {"uq_fold": ("study", "inputs", "correlation", "design"),
               "discrepancy": ("study", *_DISC_TABLES, "model"),
               "paper": ("study", "paper")}[kind]
    for t, v in data.items():
        if t not in allowed:
            raise ctx.error(t, f"unknown table for kind {kind!r}; allowed: {sorted(allowed)}")
        if not isinstance(v, dict):
            raise ctx.error(t, f"must be a table, got {v!r}")
    keys = _STUDY if kind != "paper" else ("kind", "seed", "out")
    _known(ctx, "study", study, keys)
    build = {"uq_fold": _uq_fold, "discrepancy": _discrepancy, "paper": _paper}[kind]
    return build(ctx, {t: dict(data.get(t, {})) for t in allowed})


def _known(ctx: Ctx, table: str, values: Mapping, allowed) -> None:
    for k in values:
        if k not in allowed:
            raise ctx.error(f"{table}.{k}", f"unknown key; allowed: {sorted(allowed)}")


def _path(ctx: Ctx, key: str, v: Any) -> Path | None:
    """A path (relative to ``ctx.base``) or ``false`` for none."""
    if v is False:
        return None
    if not isinstance(v, str) or not v.strip():
        raise ctx.error(key, f"must be a path (string) or false, got {v!r}")
    return resolve(v, ctx.base)


def _common(ctx: Ctx, st: dict, kind: str, cls) -> tuple[dict, str, Path | None]:
    """``[study]``: config keywords (seed, store, progress), executor spec, out folder."""
    kw: dict[str, Any] = {}
    hints = fields_of(cls)
    if "seed" in st:
        kw["seed"] = convert(ctx, "study.seed", st["seed"], hints["seed"])
    if "progress" in st:
        kw["progress"] = convert(ctx, "study.progress", st["progress"], hints["progress"])
    if "store" in st:
        kw["store"] = _path(ctx, "study.store", st["store"])
    executor = (parse_executor(st["executor"], ctx.name("study.executor"), ctx.source)
                if "executor" in st else "local")
    out = _path(ctx, "study.out", st["out"]) if "out" in st else default_out(kind)
    return kw, executor, out


def _construct(ctx: Ctx, table: str, cls, kw: dict, keymap: Mapping[str, str]):
    """``cls(**kw)``; a ValueError of the dataclass becomes a ConfigError naming the key."""
    try:
        return cls(**kw)
    except (ValueError, TypeError) as exc:
        msg = " ".join(str(exc).split())
        for key, fname in keymap.items():
            if msg.startswith(fname) or f" {fname} " in f" {msg} ":
                raise ctx.error(key, msg) from None
        raise ctx.error(table, msg) from None


# ---------------------------------------------------------------------- kinds
def _uq_fold(ctx: Ctx, t: dict) -> StudySpec:
    from . import uq_fold

    cls = uq_fold.UQFoldConfig
    kw, executor, out = _common(ctx, t["study"], "uq_fold", cls)
    kw["executor"] = "serial" if executor == "serial" else None
    hints = fields_of(cls)
    design = [n for n in hints if n not in ("inputs", "correlation", "seed", "executor",
                                            "store", "progress")]
    _known(ctx, "design", t["design"], design)
    for k, v in t["design"].items():
        kw[k] = convert(ctx, f"design.{k}", v, hints[k])
    kw["inputs"] = _inputs(ctx, t["inputs"])
    if t["correlation"]:
        _known(ctx, "correlation", t["correlation"], ("pairs",))
        kw["correlation"] = _pairs(ctx, t["correlation"].get("pairs", []))
    keymap = {f"design.{k}": k for k in design} | {"correlation.pairs": "correlation",
                                                   "inputs": "inputs"}
    cfg = _construct(ctx, "design", cls, kw, keymap)
    try:
        uq_fold.problem(cfg.inputs, cfg.correlation)
    except ValueError as exc:
        raise ctx.error("inputs", " ".join(str(exc).split())) from None
    return StudySpec("uq_fold", cfg, executor, out, ctx.source)


def _inputs(ctx: Ctx, table: dict) -> tuple:
    """``[inputs]``: a preset ``set`` and/or one ``[inputs.<name>]`` table per input."""
    import inspect

    from foldq.uq.problem import DISTRIBUTIONS

    from . import uq_fold

    preset = table.get("set", "printed" if not any(isinstance(v, dict)
                                                   for v in table.values()) else None)
    if preset is not None and preset not in ("printed", "target"):
        raise ctx.error("inputs.set", f"must be one of ['printed', 'target'], got {preset!r}")
    specs = {s.name: s for s in uq_fold.preset_inputs(preset)} if preset else {}
    for name, tab in table.items():
        if name == "set":
            continue
        key = f"inputs.{name}"
        if not isinstance(tab, dict):
            raise ctx.error(key, f"must be a table (kind = ..., parameters) or 'set', got "
                                 f"{tab!r}")
        if not name.isidentifier():
            raise ctx.error(key, "input name must be a fold-model parameter name")
        kind = tab.get("kind")
        if kind not in DISTRIBUTIONS:
            raise ctx.error(f"{key}.kind", f"must be one of {sorted(DISTRIBUTIONS)}, got "
                                           f"{kind!r}")
        sig = inspect.signature(DISTRIBUTIONS[kind]).parameters
        allowed = ("kind", "units", *sig)
        _known(ctx, key, tab, allowed)
        missing = [p for p, par in sig.items() if par.default is inspect.Parameter.empty
                   and p not in tab]
        if missing:
            raise ctx.error(f"{key}.{missing[0]}", f"missing (required for kind {kind!r})")
        params = {p: _param(ctx, f"{key}.{p}", tab[p]) for p in sig if p in tab}
        if params.get("mean") == "default":  # the fold model's default value
            from foldq import model

            if name not in model.defaults():
                raise ctx.error(f"{key}.mean", f"'default' needs a fold-model parameter, "
                                               f"{name!r} is none")
            params["mean"] = float(model.defaults()[name])
        spec = uq_fold.InputSpec.of(name, kind, str(tab.get("units", "")), **params)
        try:
            spec.to_input()
        except ValueError as exc:
            msg = " ".join(str(exc).split())
            bad = [p for p in params if f" {p} must" in msg or f" {p} " in f" {msg} "]
            raise ctx.error(f"{key}.{bad[0]}" if bad else key, msg) from None
        specs[name] = spec
    return tuple(specs.values())


def _param(ctx: Ctx, key: str, v: Any) -> Any:
    if isinstance(v, str):
        return v
    if isinstance(v, list):
        return tuple(_param(ctx, f"{key}[{i}]", x) for i, x in enumerate(v))
    return convert(ctx, key, v, float)


def _pairs(ctx: Ctx, v: Any) -> tuple:
    if not isinstance(v, list):
        raise ctx.error("correlation.pairs", f"must be a list of [name, name, r], got {v!r}")
    out = []
    for i, p in enumerate(v):
        key = f"correlation.pairs[{i}]"
        if not (isinstance(p, list) and len(p) == 3 and all(isinstance(x, str) for x in p[:2])):
            raise ctx.error(key, f"must be [input name, input name, r], got {p!r}")
        out.append((p[0], p[1], convert(ctx, f"{key}[2]", p[2], float)))
    return tuple(out)


def _discrepancy(ctx: Ctx, t: dict) -> StudySpec:
    from . import discrepancy

    cls = discrepancy.DiscrepancyConfig
    kw, executor, out = _common(ctx, t["study"], "discrepancy", cls)
    kw["executor"] = "serial" if executor == "serial" else None
    hints = fields_of(cls)
    keymap = {}
    for table, keys in _DISC_TABLES.items():
        _known(ctx, table, t[table], keys)
        for k, v in t[table].items():
            fname, key = keys[k], f"{table}.{k}"
            keymap[key] = fname
            if fname == "data":
                kw["data"] = _path(ctx, key, v)
                if kw["data"] is None:
                    raise ctx.error(key, "must be a CSV file, got false")
            elif fname == "angle_sd" and v is False:
                kw["angle_sd"] = None
            else:
                kw[fname] = convert(ctx, key, v, hints[fname])
    data = kw.get("data", discrepancy.PAPER_DATA)
    if not Path(data).is_file():
        raise ctx.error("data.measured", f"file not found: {data}")
    if t["model"]:
        _check_model(ctx, "model", t["model"])
        kw["model_fixed"] = dict(t["model"])
    _check_samples(ctx, data, kw.get("model_fixed", {}))
    if "mechanisms" in kw:  # name the first bad entry
        from foldq.model.mechanisms import MECHANISMS

        for i, m in enumerate(kw["mechanisms"]):
            if m not in MECHANISMS:
                raise ctx.error(f"candidates.mechanisms[{i}]", f"must be one of "
                                f"{sorted(MECHANISMS)}, got {m!r}")
    cfg = _construct(ctx, "candidates", cls, kw, keymap)
    return StudySpec("discrepancy", cfg, executor, out, ctx.source)


def _check_model(ctx: Ctx, key: str, params: Mapping[str, Any]) -> None:
    """Validate fold-model keywords (names and values) without solving."""
    from foldq import model

    try:
        model.check_params(dict(params))
    except (ValueError, TypeError) as exc:
        raise ctx.error(key, str(exc)) from None


def _check_samples(ctx: Ctx, data: Path, fixed: dict) -> None:
    """Enough samples, every one a valid model input (:func:`studies.discrepancy.check_samples`)."""
    from . import discrepancy, measured

    try:
        df = measured.read_measurements(data)
    except ValueError as exc:
        raise ctx.error("data.measured", str(exc).replace("\n", " ")) from None
    try:
        discrepancy.check_samples(df, fixed, Path(data).name)
    except ValueError as exc:
        raise ctx.error("data.measured", " ".join(str(exc).split())) from None


def _paper(ctx: Ctx, t: dict) -> StudySpec:
    from . import paper
    from .calibrate import CalibrationConfig

    cls = paper.PaperConfig
    kw, _, out = _common(ctx, t["study"], "paper", cls)
    hints = fields_of(cls)
    allowed = [n for n in hints if n not in ("seed", "store", "progress")]
    _known(ctx, "paper", t["paper"], allowed)
    for k, v in t["paper"].items():
        if hints[k] is CalibrationConfig:
            kw[k] = _sub_dataclass(ctx, f"paper.{k}", v, getattr(cls(), k))
        else:
            kw[k] = convert(ctx, f"paper.{k}", v, hints[k])
    cfg = _construct(ctx, "paper", cls, kw, {f"paper.{k}": k for k in allowed})
    return StudySpec("paper", cfg, "serial", out, ctx.source)


def _sub_dataclass(ctx: Ctx, key: str, table: Any, default: Any) -> Any:
    """A nested config dataclass from a sub-table (fields generated from its hints)."""
    if not isinstance(table, dict):
        raise ctx.error(key, f"must be a table, got {table!r}")
    hints = fields_of(type(default))
    _known(ctx, key, table, hints)
    kw: dict[str, Any] = {}
    for k, v in table.items():
        if k == "fixed":
            if not isinstance(v, dict):
                raise ctx.error(f"{key}.fixed", f"must be a table of model parameters, got {v!r}")
            _check_model(ctx, f"{key}.fixed", v)
            kw[k] = tuple(v.items())
        else:
            kw[k] = convert(ctx, f"{key}.{k}", v, hints[k])
    try:
        return replace(default, **kw)
    except ValueError as exc:
        raise ctx.error(key, str(exc)) from None


# ---------------------------------------------------------------------- running
@dataclass(frozen=True)
class StudyOutcome:
    """What :func:`run` returns: the study's result object and its JSON summary."""

    kind: str
    result: Any
    summary: dict
    out: Path | None


def _check_budget(spec: StudySpec, allow_large: bool, labels: Mapping[str, str] | None) -> None:
    import contextlib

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


def run(spec: StudySpec, progress: bool | None = None, allow_large: bool = False,
        labels: Mapping[str, str] | None = None) -> StudyOutcome:
    """Run a validated study (opening and closing its executor), then write its outputs.

    Parameters
    ----------
    spec : StudySpec
    progress : bool, optional
        Override the config's progress output (``False`` for ``--quiet``).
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
    store = getattr(cfg, "store", None)
    if store is not None:
        check_writable(Path(store).parent, "study.store", spec.source)
    if spec.kind == "paper":
        from . import paper

        res = paper.run(cfg)
        if spec.out is not None:
            paper.write(res, spec.out)
        return StudyOutcome("paper", res, res.to_dict(), spec.out)
    if spec.kind == "uq_fold":
        from . import uq_fold as study
    else:
        from . import discrepancy as study

        cfg = replace(cfg, out=None)  # written below, by write()
    with open_executor(spec.executor) as ex:
        extra = {"allow_large": allow_large} if spec.kind == "discrepancy" else {}
        res = study.run(replace(cfg, executor=ex, **extra))
    if not isinstance(ex, str | None):  # keep the client object out of the written config
        res = replace(res, config=replace(res.config, executor=spec.executor))
        if isinstance(getattr(res, "provenance", None), dict):
            res.provenance.setdefault("config", {})["executor"] = spec.executor
    if spec.out is not None:
        study.write(res, spec.out)
    summary = res.summary() if spec.kind == "uq_fold" else res.to_dict()
    return StudyOutcome(spec.kind, res, summary, spec.out)

