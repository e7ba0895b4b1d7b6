"""The design chain: plant → linear model → LQR gain → observer → closed-loop modes → shapers."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._config import lqr_Q, observer_poles, plant_from_config, weight_matrix
from ._linear import LinearModel, linearize, oscillatory_modes
from ._lqr import lqr_gain
from ._observer import Observer, reduced_order_observer
from ._plant import Plant
from ._shaping import Shaper, convolve, zvd


class Design(NamedTuple):
    """A controller designed on a nominal plant (a pytree of arrays).

    ``K`` (n,) the LQR gain, ``S`` the Riccati solution, ``observer`` the reduced-order
    observer, ``Q`` and ``R`` the weights used, ``plant`` the nominal plant it was designed on
    (the feedforward inverts its dynamics).
    """

    K: jnp.ndarray
    S: jnp.ndarray
    observer: Observer
    Q: jnp.ndarray
    R: jnp.ndarray
    plant: Plant


def check_stabilisable(A, B, what: str = "(A, B)") -> None:
    """PBH test on every eigenvalue with Re λ ≥ 0; raises ``ValueError`` if one is uncontrollable."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(A, 2))
    for lam in np.linalg.eigvals(A):
        if lam.real >= -1e-9 * scale:
            M = np.hstack([lam * np.eye(n) - A, B])
            s = np.linalg.svd(M / np.maximum(np.linalg.norm(M, axis=0), 1e-300), compute_uv=False)
            if s[-1] < 1e-10 * s[0] * np.sqrt(n):
                raise ValueError(f"{what} is not stabilisable: the mode at λ = {lam:.6g} cannot be "
                                 f"moved by the cart force; change the plant (e.g. a stiffness of 0 "
                                 f"decouples a link)")


def design(plant: Plant, Q, R, poles, model: LinearModel | None = None) -> Design:
    """LQR gain and reduced-order observer for ``plant`` about its upright rest point.

    **Arguments:** ``Q`` (2n, 2n), ``R`` (1, 1) weights, ``poles`` the 2n−1 observer poles.
    Validation of the values is the caller's (see `design_from_config`); this function traces.
    """
    model = linearize(plant) if model is None else model
    Q = jnp.asarray(Q, dtype=float)
    R = jnp.atleast_2d(jnp.asarray(R, dtype=float))
    K, S = lqr_gain(model.A, model.B, Q, R)
    obs = reduced_order_observer(model.A, model.B, poles)
    return Design(K[0], S, obs, Q, R, plant)


_design_jit = jax.jit(design)
_linearize_jit = jax.jit(linearize)


def design_from_config(cfg: dict) -> tuple[Plant, LinearModel, Design]:
    """Validate a resolved config and design on its plant: ``(plant, model, design)``."""
    plant = plant_from_config(cfg)
    n = 2 * plant.n_dof
    Q = lqr_Q(cfg, n)
    R = weight_matrix(cfg["lqr"]["R"], 1, "lqr.R", definite=True)
    poles = observer_poles(cfg, n - 1)
    model = _linearize_jit(plant)
    check_stabilisable(model.A, model.B, "the plant (A, B)")
    d = _design_jit(plant, Q, R, jnp.asarray(poles), model)
    if not np.all(np.isfinite(np.asarray(d.K))):
        raise ValueError("the LQR design failed: the Riccati solution is not finite for this plant and Q, R")
    return plant, model, d


def closed_loop_matrix(model: LinearModel, d: Design):
    """``A − B K`` of full-state feedback."""
    return model.A - model.B @ d.K[None, :]


def closed_loop_modes(model: LinearModel, d: Design):
    """``(ω_n, ζ)`` of each oscillatory closed-loop mode, ω_n ascending (rad/s)."""
    return oscillatory_modes(np.asarray(closed_loop_matrix(model, d)))


def mode_shapers(model: LinearModel, d: Design, factory=zvd) -> list[Shaper]:
    """One shaper per oscillatory closed-loop mode, ω_n ascending (Table III: ZVD on each)."""
    wn, zeta = closed_loop_modes(model, d)
    return [factory(w, z) for w, z in zip(wn, zeta)]


def multi_mode_shaper(shapers: list[Shaper], n_modes: int) -> Shaper | None:
    """Convolution of the first ``n_modes`` shapers (``None`` for 0: the unshaped step)."""
    if n_modes == 0:
        return None
    if n_modes > len(shapers):
        raise ValueError(f"{n_modes}-mode shaping asked, but the closed loop has only {len(shapers)} oscillatory modes")
    return convolve(*shapers[:n_modes])


def traced_modes(model: LinearModel, K, n_modes: int):
    """``(ω_n, ζ)`` of the ``n_modes`` lowest oscillatory modes of ``A − BK`` — the traceable,
    differentiable twin of `closed_loop_modes` (jit, vmap, grad; simple eigenvalues). Missing
    modes come out as NaN."""
    e = jnp.linalg.eigvals(model.A - model.B @ K[None, :])
    mag = jnp.abs(e)
    osc = e.imag > 1e-9 * jnp.maximum(1.0, mag)
    order = jnp.argsort(jnp.where(osc, mag, jnp.inf))[:n_modes]
    lam = e[order]
    wn = jnp.where(osc[order], jnp.abs(lam), jnp.nan)
    return wn, -lam.real / wn


def traced_mode_shaper(d: Design, n_modes: int, model: LinearModel | None = None) -> Shaper:
    """Convolved ZVD shapers on the ``n_modes`` lowest closed-loop modes of a design, traceable
    (the shaper follows the design under jit / vmap / grad); one impulse at 0 for ``n_modes = 0``."""
    if n_modes == 0:
        return Shaper(jnp.ones(1), jnp.zeros(1))
    model = linearize(d.plant) if model is None else model
    wn, zeta = traced_modes(model, d.K, n_modes)
    return convolve(*[zvd(wn[i], zeta[i]) for i in range(n_modes)])

