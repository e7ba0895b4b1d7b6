"""The one registry of named shapers: ``jflex shaper NAME`` and `named_shaper` read it."""

from __future__ import annotations

from ._ei import ei, three_hump_ei, two_hump_ei, validate_vtol
from ._shaper import Shaper, validate_mode
from ._zv import mzv, zv, zvd, zvdd

NAMED = {"zv": zv, "zvd": zvd, "zvdd": zvdd, "mzv": mzv,
         "ei": ei, "2hump_ei": two_hump_ei, "3hump_ei": three_hump_ei}
"""Shaper names and their designs for one mode (ω_n rad/s, ζ)."""
_NEEDS_VTOL = {"ei", "2hump_ei", "3hump_ei"}


def named_shaper(name: str, omega_n: float, zeta: float, vtol: float = 0.05) -> Shaper:
    """The shaper ``name`` (one of `NAMED`) for the mode (ω_n rad/s, ζ); ``vtol`` for the EI
    family's vibration limit."""
    if name not in NAMED:
        raise ValueError(f"shaper '{name}' is unknown: one of {', '.join(NAMED)} is accepted")
    validate_mode(omega_n, zeta)
    vtol = validate_vtol(vtol)
    f = NAMED[name]
    return f(omega_n, zeta, vtol) if name in _NEEDS_VTOL else f(omega_n, zeta)
