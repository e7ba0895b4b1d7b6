"""The design chain as one differentiable function of the tuning parameters.

``params`` → Q, R (and a scale of the observer poles) → LQR gain (differentiable Riccati
solve) → closed-loop modes (eigenvalues of ``A − BK``) → ZVD shapers on the lowest modes →
the shaped step. The shaper follows the design, as in the paper, and its impulse times carry
real gradients: the rollout integrates each impulse exactly where it falls between grid points.

**Parametrisation.** Each tuned weight is ``exp(p)``: positive, with relative steps under Adam
(the weights span orders of magnitude). A weight of exactly zero, as in the paper's Q, starts at
``zero_floor`` times the largest weight (``p`` very negative): its effect on K is below any
printed digit, it stays reachable as ``p → −∞``, and Adam's normalised steps can still raise it.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import jflex
from jflex._reference import step_reference
from jflex._shaping import Shaper, convolve, zvd


def initial_params(q_diag, r, tune, zero_floor: float) -> dict:
    """Log-parameters of the tuned entries (a dict pytree with keys among ``log_q``, ``log_r``,
    ``log_observer``)."""
    q = np.asarray(q_diag, dtype=float)
    floor = zero_floor * max(float(q.max()), float(r))
    out = {}
    if "Q" in tune:
        out["log_q"] = jnp.asarray(np.log(np.maximum(q, floor)))
    if "R" in tune:
        out["log_r"] = jnp.asarray(np.log(float(r)))
    if "observer" in tune:
        out["log_observer"] = jnp.zeros(())
    return out


def weights(params: dict, q_diag, r, poles):
    """``(Q diagonal, R, observer poles)`` of ``params``; untuned ones from the config."""
    q = jnp.exp(params["log_q"]) if "log_q" in params else jnp.asarray(q_diag, dtype=float)
    rr = jnp.exp(params["log_r"]) if "log_r" in params else jnp.asarray(float(r))
    p = jnp.asarray(poles)
    if "log_observer" in params:
        p = p * jnp.exp(params["log_observer"])
    return q, rr, p


def closed_loop_modes(model: jflex.LinearModel, K, n_modes: int):
    """``(ω_n, ζ)`` of the ``n_modes`` lowest oscillatory modes of ``A − BK``, traceable and
    differentiable (simple eigenvalues). Missing modes come out as NaN."""
    e = jnp.linalg.eigvals(model.A - model.B @ K[None, :])
    mag = jnp.abs(e)
    osc = e.imag > 1e-9 * jnp.maximum(1.0, mag)
    order = jnp.argsort(jnp.where(osc, mag, jnp.inf))[:n_modes]
    lam = e[order]
    wn = jnp.where(osc[order], jnp.abs(lam), jnp.nan)
    return wn, -lam.real / wn


def shaper_of(model, K, n_modes: int) -> Shaper:
    """The convolution of ZVD shapers on the ``n_modes`` lowest closed-loop modes."""
    if n_modes == 0:
        return Shaper(jnp.ones(1), jnp.zeros(1))
    wn, zeta = closed_loop_modes(model, K, n_modes)
    return convolve(*[zvd(wn[i], zeta[i]) for i in range(n_modes)])


def design_chain(params: dict, plant, model, q_diag, r, poles, n_modes: int, move: float):
    """``(design, reference)`` of ``params`` — the whole chain, traceable and differentiable."""
    q, rr, p = weights(params, q_diag, r, poles)
    d = jflex.design(plant, jnp.diag(q), rr, p, model)
    return d, step_reference(shaper_of(model, d.K, n_modes), move)
