"""Validation of config values generated from dataclass fields (type hints + metadata).

A config dataclass declares its fields with type hints; optional ``metadata`` gives bounds::

    n_mc: int = field(default=512, metadata={"min": 2})
    band_values: tuple[float, ...] = field(default=(0.6,), metadata={"min": 0, "open": True})

:func:`convert` checks one TOML value against a field (``int``, ``float``, ``bool``, ``str``,
``X | None`` with ``false`` for None, ``tuple[X, ...]`` element by element, bounds on numbers
and on tuple elements) and raises :class:`ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ConfigError", "Ctx", "Hint", "fields_of", "convert"]


class ConfigError(ValueError):
    """Invalid study configuration; the message is one line naming the file and key."""


@dataclass
class Ctx:
    """Validation context: the file name, the folder for relative paths, key labels."""

    source: str
    base: Path
    labels: Mapping[str, str] = field(default_factory=dict)

    def name(self, key: str) -> str:
        cut = min((i for i in (key.find("["), key.find(":")) if i >= 0), default=len(key))
        return self.labels.get(key[:cut], key[:cut]) + key[cut:]

    def error(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {self.name(key)}: {msg}")


@dataclass(frozen=True)
class Hint:
    """A field's type and bounds (from its ``metadata``)."""

    type: Any
    min: float | None = None
    open: bool = False
    max: float | None = None


def fields_of(cls) -> dict[str, Hint]:
    """``{field name: Hint}`` of a dataclass, in declaration order."""
    hints = typing.get_type_hints(cls)
    return {f.name: Hint(hints[f.name], f.metadata.get("min"), bool(f.metadata.get("open")),
                         f.metadata.get("max"))
            for f in dataclasses.fields(cls)}


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _bounds_text(h: Hint, default_min: float | None) -> str:
    lo = h.min if h.min is not None else default_min
    out = ""
    if lo is not None:
        out += f" {'>' if h.open else '>='} {lo:g}"
    if h.max is not None:
        out += f"{' and' if lo is not None else ''} <= {h.max:g}"
    return out


def _in_bounds(v: float, h: Hint, default_min: float | None) -> bool:
    lo = h.min if h.min is not None else default_min
    if lo is not None and not (v > lo if h.open else v >= lo):
        return False
    return h.max is None or v <= h.max


def convert(ctx: Ctx, key: str, v: Any, hint: Hint | Any) -> Any:
    """``v`` checked against ``hint`` (a :class:`Hint` or a bare type); ConfigError if not."""
    h = hint if isinstance(hint, Hint) else Hint(hint)
    t = h.type
    origin, args = typing.get_origin(t), typing.get_args(t)
    if origin in (typing.Union, types.UnionType):
        if type(None) in args and v is False:
            return None
        inner = [a for a in args if a is not type(None)]
        return convert(ctx, key, v, Hint(inner[0], h.min, h.open, h.max))
    if origin is tuple:
        elem = args[0] if args else Any
        if not isinstance(v, list):
            raise ctx.error(key, f"must be a list, got {v!r}")
        return tuple(convert(ctx, f"{key}[{i}]", x, Hint(elem, h.min, h.open, h.max))
                     for i, x in enumerate(v))
    if t is bool:
        if not isinstance(v, bool):
            raise ctx.error(key, f"must be true or false, got {v!r}")
        return v
    if t is int:
        if not _is_int(v) or not _in_bounds(v, h, 0):
            raise ctx.error(key, f"must be an integer{_bounds_text(h, 0)}, got {v!r}")
        return int(v)
    if t is float:
        ok = (_is_int(v) or isinstance(v, float)) and math.isfinite(v)
        if not ok or not _in_bounds(v, h, None):
            raise ctx.error(key, f"must be a finite number{_bounds_text(h, None)}, got {v!r}")
        return float(v)
    if t is str:
        if not isinstance(v, str):
            raise ctx.error(key, f"must be a string, got {v!r}")
        return v
    raise ctx.error(key, "cannot be set from a config file")


def check_bounds(obj) -> None:
    """ValueError naming the first field of dataclass ``obj`` outside its metadata bounds.

    Called from ``__post_init__`` so that the API and the TOML files share one rule.
    """
    for name, h in fields_of(type(obj)).items():
        if h.min is None and h.max is None:
            continue
        v = getattr(obj, name)
        vals = v if isinstance(v, tuple) else (v,)
        for i, x in enumerate(vals):
            if isinstance(x, bool) or not isinstance(x, int | float):
                continue
            if not math.isfinite(x) or not _in_bounds(x, h, None):
                where = f"{name}[{i}]" if isinstance(v, tuple) else name
                raise ValueError(f"{where} must be{_bounds_text(h, None)}, got {x!r}")
