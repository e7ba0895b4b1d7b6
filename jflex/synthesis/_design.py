"""The design chain: plant → linear model → LQR gain → observer → closed-loop modes → shapers.

Numerics only: `jflex.design_from_config` (in `jflex.configuration._experiment`) is the config's way in.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..plant._linear import LinearModel, linearize
from ._lqr import lqr_gain
from ._observer import Observer, reduced_order_observer
from ..plant._plant import Plant
from ..shaping import Shaper, convolve, zvd


class Design(NamedTuple):
    """A controller designed on a nominal plant (a pytree of arrays).

    ``K`` (n,) the LQR gain, ``S`` the Riccati solution, ``observer`` the reduced-order
    observer, ``Q`` and ``R`` the weights used, ``plant`` the nominal plant it was designed on
    (the feedforward inverts its dynamics). With integral action, ``Ki`` is the gain on
    ``ξ = ∫ (y − r) dt`` and ``W`` its weight: the LQR is designed on the plant augmented by
    ``ξ̇ = x`` (`integral_plant`), ``K = [K, Ki]`` its gain and ``S`` its Riccati solution;
    both are None without. ``integral_band`` (m) gates the integration to errors within about
    that band, ``ξ̇ = e·exp(−(e/band)²)`` (None: ``ξ̇ = e``).
    """

    K: jnp.ndarray
    S: jnp.ndarray
    observer: Observer
    Q: jnp.ndarray
    R: jnp.ndarray
    plant: Plant
    Ki: jnp.ndarray | None = None
    W: jnp.ndarray | None = None
    integral_band: jnp.ndarray | None = None


def integral_plant(A, B):
    """``(A_a, B_a)``: the plant augmented by the integral of its cart position, ``ξ̇ = x``
    (python-control's ``integral_action`` form with ``C = e₁ᵀ``)."""
    nx = A.shape[0]
    A_a = jnp.zeros((nx + 1, nx + 1)).at[:nx, :nx].set(A).at[nx, 0].set(1.0)
    return A_a, jnp.concatenate([B, jnp.zeros((1, B.shape[1]))])


def integral_weights(Q, W):
    """``blockdiag(Q, W)``: the weights of the augmented plant."""
    nx = Q.shape[0]
    return jnp.zeros((nx + 1, nx + 1)).at[:nx, :nx].set(Q).at[nx, nx].set(W)


def design(plant: Plant, Q, R, poles, model: LinearModel | None = None, integral=None,
           integral_band=None) -> Design:
    """LQR gain and reduced-order observer for ``plant`` about its upright rest point.

    **Arguments:** ``Q`` (2n, 2n), ``R`` (1, 1) weights, ``poles`` the 2n−1 observer poles,
    ``integral`` the weight ``W`` on the integral of the cart position's error (None: no
    integral action), ``integral_band`` its gate (m; None: none). Validation of the values is the caller's (see
    `jflex.design_from_config`); this function traces.
    """
    model = linearize(plant) if model is None else model
    Q = jnp.asarray(Q, dtype=float)
    R = jnp.atleast_2d(jnp.asarray(R, dtype=float))
    obs = reduced_order_observer(model.A, model.B, poles)
    if integral is None:
        K, S = lqr_gain(model.A, model.B, Q, R)
        return Design(K[0], S, obs, Q, R, plant)
    W = jnp.asarray(integral, dtype=float)
    K, S = lqr_gain(*integral_plant(model.A, model.B), integral_weights(Q, W), R)
    nx = Q.shape[0]
    band = None if integral_band is None else jnp.asarray(integral_band, dtype=float)
    return Design(K[0, :nx], S, obs, Q, R, plant, K[0, nx], W, band)


def closed_loop_matrix(d: Design, model: LinearModel | None = None):
    """``A − B K`` of full-state feedback (``model`` is ``linearize(d.plant)`` when given); with
    integral action, that of the augmented plant on ``(x, ξ)``."""
    model = linearize(d.plant) if model is None else model
    if d.Ki is None:
        return model.A - model.B @ d.K[None, :]
    A_a, B_a = integral_plant(model.A, model.B)
    return A_a - B_a @ jnp.concatenate([d.K, d.Ki[None]])[None, :]


def _lowest_modes(e, n_modes: int | None, xp):
    """``(ω_n, ζ)`` of the ``n_modes`` lowest oscillatory eigenvalues ``e`` (all with None),
    in the array module ``xp`` (NumPy eagerly, jax.numpy when traced)."""
    mag = xp.abs(e)
    osc = e.imag > 1e-9 * xp.maximum(1.0, mag)
    if n_modes is None:
        n_modes = int(np.sum(osc))
    order = xp.argsort(xp.where(osc, mag, xp.inf))[:n_modes]
    lam = e[order]
    wn = xp.where(osc[order], xp.abs(lam), xp.nan)
    return wn, -lam.real / wn


def closed_loop_modes(d: Design, n_modes: int | None = None, model: LinearModel | None = None):
    """``(ω_n, ζ)`` of the ``n_modes`` lowest oscillatory modes of ``A − BK``, ω_n ascending
    (rad/s). With ``n_modes`` given it traces and differentiates (simple eigenvalues; missing
    modes come out as NaN); with None, every oscillatory mode, eagerly in NumPy (no compilation;
    its eigenvalues equal jax's bit for bit here)."""
    A_cl = closed_loop_matrix(d, model)
    if n_modes is None:
        return _lowest_modes(np.linalg.eigvals(np.asarray(A_cl)), None, np)
    return _lowest_modes(jnp.linalg.eigvals(A_cl), n_modes, jnp)


def mode_shapers(d: Design, n_modes: int | None = None, model: LinearModel | None = None,
                 factory=zvd) -> list[Shaper]:
    """One shaper per closed-loop mode (`closed_loop_modes`), ω_n ascending (Table III: ZVD)."""
    wn, zeta = closed_loop_modes(d, n_modes, model)
    return [factory(wn[i], zeta[i]) for i in range(wn.shape[0])]


def mode_shaper(d: Design, n_modes: int, model: LinearModel | None = None, factory=zvd) -> Shaper:
    """The shapers on the ``n_modes`` lowest closed-loop modes, convolved (one impulse at 0 for
    ``n_modes = 0``: the unshaped step); traceable, so the shaper follows the design under
    jit / vmap / grad."""
    if n_modes == 0:
        return Shaper(jnp.ones(1), jnp.zeros(1))
    return convolve(*mode_shapers(d, n_modes, model, factory))
