"""The plant values an identification fits: ``plant.FIELD`` or ``plant.FIELD[i]`` keys, parsed,
checked, started, and set into a `jflex.Plant` (traced) or a config (concrete)."""

from __future__ import annotations

import re
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

import jflex

SCALARS = ("cart_mass", "gravity", "cart_friction", "cart_coulomb", "coulomb_velocity", "cart_stiction",
           "stribeck_velocity")
ARRAYS = ("link_masses", "link_lengths", "joint_stiffness", "joint_damping")
_KEY = re.compile(r"^plant\.([a-z_]+)(?:\[(0|[1-9]\d*)\])?$")


class FitKey(NamedTuple):
    """One fitted value: ``key`` as written, the `Plant` ``field``, the element ``index`` (None
    for a scalar), the ``start`` value (> 0: the fit runs in its logarithm) and the bounds
    ``low`` < ``high`` the value is kept within (0 and inf: none)."""

    key: str
    field: str
    index: int | None
    start: float
    low: float = 0.0
    high: float = float("inf")


def _start_heuristic(field: str, index, plant, records) -> float:
    """Where a value that is 0 in the config starts: a joint damper of 10⁻⁴ s times its stiffness
    (ζ ≈ 3 % for the paper's 639 rad/s mode), cart friction of 0.1 N·s/m per kg, Coulomb
    friction of 2 % of the records' largest force, a breakaway force 1.5 times the Coulomb force."""
    if field == "joint_damping":
        return 1e-4 * float(np.asarray(plant.joint_stiffness)[index]) or 1e-4
    if field == "cart_friction":
        return 0.1 * float(plant.cart_mass + jnp.sum(plant.link_masses))
    if field == "cart_coulomb":
        return 0.02 * max(float(np.max(np.abs(r.u))) for r in records)
    if field == "cart_stiction":
        coulomb = plant.cart_coulomb
        return 1.5 * (float(coulomb) if coulomb is not None else _start_heuristic("cart_coulomb", None, plant, records))
    raise ValueError(f"--fit plant.{field} starts at 0, and a fit runs in the logarithm of a positive value: "
                     f"give a start as --fit plant.{field}=START")


def positive_number(text: str, malformed: str, not_positive: str) -> float:
    """``text`` as a positive finite float; else ``ValueError(malformed)`` or ``(not_positive)``."""
    try:
        v = float(text)
    except ValueError:
        raise ValueError(malformed) from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(not_positive)
    return v


def _bounds(item: str, text: str) -> tuple[float, float]:
    """``LOW:HIGH`` of ``KEY=START:LOW:HIGH``: 0 < LOW < HIGH, finite."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"--fit {item} is malformed: expected KEY=START:LOW:HIGH (e.g. "
                         f"plant.joint_stiffness[1]=450:300:700)")
    low, high = (positive_number(t, f"--fit {item}: {w} '{t}' is not a number",
                                 f"--fit {item}: {w} must be a positive finite number (the fit runs in the value's "
                                 f"logarithm)") for t, w in zip(parts, ("LOW", "HIGH")))
    if low >= high:
        raise ValueError(f"--fit {item}: LOW {low:g} must be below HIGH {high:g}")
    return low, high


def parse_fit(item: str, plant: jflex.Plant, records) -> FitKey:
    """``KEY``, ``KEY=START`` (``plant.joint_stiffness[1]=450``) or ``KEY=START:LOW:HIGH``
    (START may be empty: the default start), checked against ``plant``."""
    key, _, start_text = item.replace(" ", "").partition("=")
    start_text, colon, bound_text = start_text.partition(":")
    m = _KEY.match(key)
    if not m:
        raise ValueError(f"--fit {item!r} is malformed: expected plant.KEY or plant.KEY[i], optionally =START or "
                         f"=START:LOW:HIGH (e.g. plant.joint_stiffness[1] or plant.cart_coulomb=0.1:0.01:1)")
    field, idx = m.group(1), m.group(2)
    if field not in SCALARS + ARRAYS:
        raise ValueError(f"--fit {key}: unknown plant key '{field}' (one of {', '.join(SCALARS + ARRAYS)})")
    full = jflex.with_terms(plant)
    if field in ARRAYS:
        n = plant.n_links
        if idx is None:
            raise ValueError(f"--fit {key}: plant.{field} has {n} elements; fit one as plant.{field}[0]")
        if int(idx) >= n:
            raise ValueError(f"--fit {key}: index {idx} is out of range for plant.{field} (0 … {n - 1})")
        index, nominal = int(idx), float(np.asarray(getattr(full, field))[int(idx)])
    else:
        if idx is not None:
            raise ValueError(f"--fit {key}: plant.{field} is a scalar and takes no index")
        index, nominal = None, float(np.asarray(getattr(full, field)))
    low, high = _bounds(item, bound_text) if colon else (0.0, float("inf"))
    if start_text:
        start = positive_number(start_text, f"--fit {item}: START '{start_text}' is not a number",
                                f"--fit {item}: START must be a positive finite number (the fit runs in its logarithm)")
    else:
        start = nominal if nominal > 0 else _start_heuristic(field, index, plant, records)
    if not low <= start <= high:
        raise ValueError(f"--fit {item}: the start {start:g} is outside LOW:HIGH = {low:g}:{high:g}")
    return FitKey(key, field, index, start, low, high)


def parse_fits(items, plant, records) -> list[FitKey]:
    if not items:
        raise ValueError("identify needs at least one --fit plant.KEY (e.g. --fit plant.joint_stiffness[0])")
    fits = [parse_fit(it, plant, records) for it in items]
    keys = [f.key for f in fits]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup:
        raise ValueError(f"--fit {dup} is given twice")
    return fits


def plant_at(plant: jflex.Plant, fits: list[FitKey], values) -> jflex.Plant:
    """``plant`` (with every term an array) with the fitted values set (``values`` (P,), traced)."""
    out = jflex.with_terms(plant)
    for j, f in enumerate(fits):
        leaf = getattr(out, f.field)
        out = out._replace(**{f.field: leaf.at[f.index].set(values[j]) if f.index is not None else values[j]})
    return out


def config_at(cfg: jflex.Config | dict, fits: list[FitKey], values) -> jflex.Config:
    """The config with the fitted values in place (``--write-config``)."""
    p = jflex.as_config(cfg).plant
    n = len(p.link_masses) if p.beam is None else p.beam["n_links"]
    fitted: dict = {}
    for f, v in zip(fits, values):
        if f.index is None:
            fitted[f.field] = float(v)
            continue
        current = list(fitted.get(f.field) or getattr(p, f.field) or [0.0] * n)
        current[f.index] = float(v)
        fitted[f.field] = current
    return jflex.config_with(cfg, {"plant": fitted}, validate=False)
