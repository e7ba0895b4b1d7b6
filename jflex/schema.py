"""The config schema's parts: value checks that name the key and what is accepted, and `Section`,
how a package plugs a section of its own into jflex's config (entry-point group
``jflex.config``; ``tuning`` plugs in ``[tuning]`` so)."""

from __future__ import annotations

import math
from typing import Callable, NamedTuple


class Section(NamedTuple):
    """A config section: its ``name`` (the TOML table), its ``defaults`` (TOML values, nested
    tables allowed) and ``validate(cfg)``, given the `jflex.Config` (its own table is
    ``cfg.table(name)``), which raises a one-line ``ValueError`` naming the key."""

    name: str
    defaults: dict
    validate: Callable[[dict], object]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def number(value, where: str, what: str = "a number", lo=None, hi=None, lo_open: bool = False) -> float:
    """``value`` as a float: a finite number (not NaN, not ±inf) in ``[lo, hi]`` (``(lo, hi]``
    with ``lo_open``); else ``ValueError("{where} = {value} is invalid: expected {what}")``."""
    bad = not _is_number(value) or not math.isfinite(value)
    if not bad:
        v = float(value)
        bad = (lo is not None and (v < lo or (lo_open and v == lo))) or (hi is not None and v > hi)
    if bad:
        finite = "" if (not _is_number(value) or math.isfinite(value)) else " (finite)"
        raise ValueError(f"{where} = {value!r} is invalid: expected {what}{finite}")
    return float(value)


def number_list(value, where: str) -> list[float]:
    """A finite number or a list of finite numbers, as a list of floats."""
    if _is_number(value):
        value = [value]
    if not isinstance(value, list) or not all(_is_number(v) for v in value):
        raise ValueError(f"{where} = {value!r} is invalid: expected a list of numbers")
    if not all(math.isfinite(v) for v in value):
        raise ValueError(f"{where} = {value!r} is invalid: every entry must be finite (no nan or inf)")
    return [float(v) for v in value]


# seeds and counts beyond this overflow NumPy's and XLA's 64-bit integers
INT_MAX = 2**63 - 1


def integer(value, where: str, lo: int, hi: int = INT_MAX) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        span = f"≥ {lo}" if hi == INT_MAX else f"in {lo} … {hi}"
        raise ValueError(f"{where} = {value!r} is invalid: expected an integer {span}")
    return value


def choice(value, where: str, options) -> str:
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{where} = {value!r} is invalid: one of {', '.join(options)} is accepted")
    return value
