"""Objectives on rollout metrics: the default settle-fast objective and batch aggregation."""

from __future__ import annotations

import jax.numpy as jnp
from jax.scipy.special import logsumexp

from jflex import Metrics

from ._spec import TuningSpec


def excess(value, bound):
    """Squared relative excess over a bound, ``max(0, value/bound − 1)²`` (0 inside)."""
    return jnp.square(jnp.maximum(value / bound - 1.0, 0.0))


def settle_objective(m: Metrics, spec: TuningSpec):
    """Move the cart and settle: the smooth settling time ``t_settle_soft`` (s) plus penalties
    ``weight_u · excess(u_max, u_max_bound) + weight_theta · Σ_i excess(|θ_i|max, θ bound)``,
    plus ``weight_tail · band_excess`` where that weight is set (a gradient that does not vanish
    when the loop does not settle within the horizon)."""
    theta_bound = jnp.deg2rad(spec.theta_max_deg)
    out = (m.t_settle_soft + spec.weight_u * excess(m.u_max, spec.u_max)
           + spec.weight_theta * jnp.sum(excess(m.q_max[1:], theta_bound)))
    return out + spec.weight_tail * m.band_excess if spec.weight_tail else out


def aggregate(values, mode: str, temperature: float):
    """One number from the objectives of a batch: ``mean``, or ``worst`` as a soft maximum
    ``τ log Σ exp(v/τ)`` (an upper bound of the maximum within ``τ log n``; hard max at τ = 0)."""
    if mode in ("none", "mean"):
        return jnp.mean(values)
    if temperature == 0:
        return jnp.max(values)
    return temperature * logsumexp(values / temperature)
