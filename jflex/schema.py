"""The config schema's parts: value checks that name the key and what is accepted, and `Section`,
how a package plugs a section of its own into jflex's config (entry-point group
``jflex.config``; ``tuning`` plugs in ``[tuning]`` so)."""

from __future__ import annotations

from typing import Callable, NamedTuple


class Section(NamedTuple):
    """A config section: its ``name`` (the TOML table), its ``defaults`` (TOML values, nested
    tables allowed) and ``validate(cfg)``, which raises a one-line ``ValueError`` naming the key."""

    name: str
    defaults: dict
    validate: Callable[[dict], object]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def number(value, where: str, what: str = "a number", lo=None, hi=None, lo_open: bool = False) -> float:
    """``value`` as a float: a number, not NaN, in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``);
    else ``ValueError("{where} = {value} is invalid: expected {what}")``."""
    bad = not _is_number(value) or value != value
    if not bad:
        v = float(value)
        bad = (lo is not None and (v < lo or (lo_open and v == lo))) or (hi is not None and v > hi)
    if bad:
        raise ValueError(f"{where} = {value!r} is invalid: expected {what}")
    return float(value)


def number_list(value, where: str) -> list[float]:
    """A number or a list of numbers, as a list of floats."""
    if _is_number(value):
        value = [value]
    if not isinstance(value, list) or not all(_is_number(v) for v in value):
        raise ValueError(f"{where} = {value!r} is invalid: expected a list of numbers")
    return [float(v) for v in value]


def integer(value, where: str, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ValueError(f"{where} = {value!r} is invalid: expected an integer ≥ {lo}")
    return value


def choice(value, where: str, options) -> str:
    if value not in options:
        raise ValueError(f"{where} = {value!r} is invalid: one of {', '.join(options)} is accepted")
    return value
