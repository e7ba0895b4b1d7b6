"""What a rollout measures: the `Metrics` pytree and the one registry of metric names.

Every table, JSON file and sweep array names its metrics through `metric_arrays`, so a metric
is added in one place. Peaks are those of the continuous trajectory (`jflex.simulation._peaks`); the
accumulators that compute them step by step are in `jflex.simulation._accumulators`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np


class Metrics(NamedTuple):
    """Per-rollout results; N = number of links, n = N + 1 coordinates.

    ``q_max`` (n,) peak |q| (m, rad), ``dq_max`` (n,) peak |q̇| (m/s, rad/s), ``u_max`` peak |u|
    (N), ``t_settle`` the last time the cart is outside its band or |θ1| above its tolerance (s),
    ``settled`` whether it is inside both at the end, ``residual`` (N,) peak |θ_i| after
    ``residual_start`` (rad), ``diverged`` and ``t_diverged`` (s, ``inf`` if not).

    ``t_settle_soft`` (s) is a smooth surrogate of ``t_settle`` for gradients:
    ``(1/β) log(∫₀ᵀ β e^{βt} s(t) dt + 1)`` with ``s`` a C¹ smoothstep indicator of being outside
    the bands (rising over ±``soft_width`` of each tolerance) and β = ``soft_rate``. If ``s`` is 1 up to
    ``t_s`` and 0 after, it equals ``t_s`` exactly; earlier excursions count with weight
    ``e^{−β(t_s − t)}``, so it tracks the *last* exit, and every term is differentiable.
    ``band_excess`` (s) is the time-weighted excess over the bands, ``∫₀ᵀ (t/T)·(e_x + e_θ) dt``
    with ``e = max(0, |error| / tol − 1)``: zero inside both, and its gradient does not vanish
    while the loop is outside them, also past a horizon the loop does not settle within.
    """

    q_max: jnp.ndarray
    dq_max: jnp.ndarray
    u_max: jnp.ndarray
    t_settle: jnp.ndarray
    settled: jnp.ndarray
    residual: jnp.ndarray
    diverged: jnp.ndarray
    t_diverged: jnp.ndarray
    t_settle_soft: jnp.ndarray
    band_excess: jnp.ndarray


FLAGS = ("settled", "diverged")


def table4_names(n_links: int) -> list[str]:
    """The Table IV cells, in the paper's order: ``x_max, theta{i}_max_deg, dx_max,
    dtheta{i}_max, u_max`` (degrees for angles, rad/s for rates, m, N)."""
    r = range(1, n_links + 1)
    return ["x_max", *[f"theta{i}_max_deg" for i in r], "dx_max", *[f"dtheta{i}_max" for i in r], "u_max"]


def metric_names(n_links: int) -> list[str]:
    """Every per-rollout metric: the Table IV cells, ``t_s``, ``residual{i}_deg`` and the flags."""
    return [*table4_names(n_links), "t_s", *[f"residual{i}_deg" for i in range(1, n_links + 1)], *FLAGS]


_LABELS = (("theta", "_max_deg", "peak |θ{i}| (deg)"), ("dtheta", "_max", "peak |dθ{i}/dt| (rad/s)"),
           ("residual", "_deg", "residual vibration of θ{i} (deg)"))
_FIXED_LABELS = {"x_max": "peak x (m)", "dx_max": "peak |dx/dt| (m/s)", "u_max": "peak |u| (N)",
                 "t_s": "settling time t_s (s)", "t_s_soft": "smooth settling time (s)"}


def metric_label(name: str) -> str:
    """An axis label with the unit for a metric of `metric_names` (the name itself if unknown)."""
    if name in _FIXED_LABELS:
        return _FIXED_LABELS[name]
    for head, tail, label in _LABELS:
        core = name[len(head):len(name) - len(tail)] if name.startswith(head) and name.endswith(tail) else ""
        if core.isdigit():
            return label.format(i=core)
    return name


def metric_arrays(m: Metrics) -> dict:
    """The metrics under the names of `metric_names` (one rollout, or a batch: leading axes kept)."""
    n_links = m.q_max.shape[-1] - 1
    out = {"x_max": m.q_max[..., 0]}
    out.update({f"theta{i}_max_deg": jnp.degrees(m.q_max[..., i]) for i in range(1, n_links + 1)})
    out["dx_max"] = m.dq_max[..., 0]
    out.update({f"dtheta{i}_max": m.dq_max[..., i] for i in range(1, n_links + 1)})
    out["u_max"] = m.u_max
    out["t_s"] = m.t_settle
    out.update({f"residual{i}_deg": jnp.degrees(m.residual[..., i - 1]) for i in range(1, n_links + 1)})
    out["settled"] = m.settled
    out["diverged"] = m.diverged
    return out


def table4(m: Metrics) -> dict:
    """The Table IV cells of one rollout as the paper prints them (`table4_names`), floats."""
    arrays = metric_arrays(m)
    return {k: float(arrays[k]) for k in table4_names(m.q_max.shape[-1] - 1)}


def summary(m: Metrics) -> dict:
    """Table IV cells plus settling, residual vibration and divergence, JSON-ready."""
    out = table4(m)
    out["t_s"] = float(m.t_settle)
    out["t_s_soft"] = float(m.t_settle_soft)
    out["settled"] = bool(m.settled)
    out["residual_deg"] = [float(v) for v in np.degrees(np.asarray(m.residual))]
    out["diverged"] = bool(m.diverged)
    out["t_diverged"] = float(m.t_diverged) if bool(m.diverged) else None
    return out
