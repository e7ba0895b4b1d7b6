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


def design_chain(params: dict, plant, model, q_diag, r, poles, n_modes: int, move: float):
    """``(design, reference)`` of ``params`` — the whole chain, traceable and differentiable."""
    q, rr, p = weights(params, q_diag, r, poles)
    d = jflex.design(plant, jnp.diag(q), rr, p, model)
    return d, jflex.step_reference(jflex.mode_shaper(d, n_modes, model), move)
