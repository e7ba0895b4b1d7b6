"""The design chain as one differentiable function of the tuning parameters.

``params`` → Q, R, the integral's weight (and a scale of the observer poles) → LQR gain (differentiable Riccati
solve) → closed-loop modes (eigenvalues of ``A − BK``) → ZVD shapers on the lowest modes →
the shaped step. The shaper follows the design, as in the paper, unless it is tuned itself
(``shaper_*`` parameters, `tuning._shaper`): then its impulses are parameters of their own.
Either way its impulse times carry real gradients: the rollout integrates each impulse exactly
where it falls between grid points.

**Parametrisation.** Each tuned weight is ``exp(p)``: positive, with relative steps under Adam
(the weights span orders of magnitude). A weight of exactly zero, as in the paper's Q, starts at
``zero_floor`` times the largest weight (``p`` very negative): its effect on K is below any
printed digit, it stays reachable as ``p → −∞``, and Adam's normalised steps can still raise it.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

import jflex

from ._shaper import params_shaper


def initial_params(q_diag, r, tune, zero_floor: float, integral=None, gain=None) -> dict:
    """Log-parameters of the tuned entries (a dict pytree with keys among ``log_q``, ``log_r``,
    ``log_observer``, ``log_integral`` (from the weight ``integral``) and ``log_compensation``
    (from the compensation's ``gain``))."""
    q = np.asarray(q_diag, dtype=float)
    floor = zero_floor * max(float(q.max()), float(r))
    out = {}
    if "integral" in tune:
        out["log_integral"] = jnp.asarray(np.log(float(integral)))
    if "compensation" in tune:
        out["log_compensation"] = jnp.asarray(np.log(float(gain)))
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


def integral_of(params: dict, integral):
    """The integral action's weight: tuned, or the config's (None: none)."""
    return jnp.exp(params["log_integral"]) if "log_integral" in params else integral


def compensation_of(params: dict, comp):
    """The friction compensation with its tuned gain (``comp`` itself when it is not tuned)."""
    if "log_compensation" not in params:
        return comp
    return dataclasses.replace(comp, gain=jnp.exp(params["log_compensation"]))


def design_chain(params: dict, plant, model, q_diag, r, poles, n_modes: int, move: float,
                 max_duration: float | None = None, integral=None, integral_band=None):
    """``(design, reference)`` of ``params`` — the whole chain, traceable and differentiable.
    The reference's shaper is the tuned one if ``params`` hold it (``max_duration`` its bound
    in s), else the ZVD shapers of the design's ``n_modes`` lowest modes; ``integral`` the
    config's integral weight (None: no integral action) unless it is tuned, ``integral_band`` its gate."""
    q, rr, p = weights(params, q_diag, r, poles)
    d = jflex.design(plant, jnp.diag(q), rr, p, model, integral_of(params, integral), integral_band)
    if "shaper_logits" in params and not max_duration:
        raise ValueError("a tuned shaper needs its bound max_duration (s) > 0")
    shaper = (params_shaper(params, max_duration) if "shaper_logits" in params
              else jflex.mode_shaper(d, n_modes, model))
    return d, jflex.step_reference(shaper, move)
