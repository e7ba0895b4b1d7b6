"""Linearisation about a nominal point (eqs. (6)–(15)), state space, ctrb / obsv, modal data."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..numerics._linalg import spd_solve
from ._plant import (Plant, damping_matrix, gravity_jacobian_at_rest, inverse_dynamics, mass_matrix,
                     stiffness_matrix)


class LinearModel(NamedTuple):
    """``M_L q̈ + N_L q̇ + G_L q = u`` (eq. (6)) and its state space ``ẋ = A x + B u, y = C x``.

    The state is ``x = (q, q̇)`` (eq. (15)); the input is the cart force; ``C`` measures the cart
    position.
    """

    M_L: jnp.ndarray
    N_L: jnp.ndarray
    G_L: jnp.ndarray
    A: jnp.ndarray
    B: jnp.ndarray
    C: jnp.ndarray


def linearize(plant: Plant, q_n=None, dq_n=None, ddq_n=None) -> LinearModel:
    """Linearise eq. (1) about the nominal point ``(θ_n, θ̇_n, θ̈_n)`` (upright rest by default).

    ``M_L = ∂τ/∂θ̈``, ``N_L = ∂τ/∂θ̇``, ``G_L = ∂τ/∂θ`` of the inverse dynamics ``τ(θ, θ̇, θ̈)``
    (eq. (7)) at the nominal point, which reduce to eqs. (11)–(13) at rest; then
    ``A = [[0, I], [-M_L⁻¹G_L, -M_L⁻¹N_L]]`` and ``B = [0; M_L⁻¹ e1]`` (eq. (14)). The nominal
    torque ``τ_n`` is ``inverse_dynamics(plant, q_n, dq_n, ddq_n)``. The viscous friction and
    damping enter ``N_L``; Coulomb friction is left out (it stays in the nonlinear plant).
    """
    n = plant.n_dof
    if q_n is None and dq_n is None and ddq_n is None:
        M_L, N_L, G_L = _rest_terms(plant)
    else:
        zero = jnp.zeros(n)
        q_n = zero if q_n is None else jnp.asarray(q_n, dtype=float)
        dq_n = zero if dq_n is None else jnp.asarray(dq_n, dtype=float)
        ddq_n = zero if ddq_n is None else jnp.asarray(ddq_n, dtype=float)
        viscous = plant._replace(cart_coulomb=None, cart_stiction=None)
        G_L, N_L, M_L = jax.jacfwd(lambda q, dq, ddq: inverse_dynamics(viscous, q, dq, ddq),
                                   argnums=(0, 1, 2))(q_n, dq_n, ddq_n)
    # one solve for all three right-hand sides
    X = spd_solve(M_L, jnp.concatenate([G_L, N_L, jnp.eye(n)[:, :1]], axis=1))
    Minv_G, Minv_N, Minv_e1 = X[:, :n], X[:, n:2 * n], X[:, 2 * n]
    A = jnp.block([[jnp.zeros((n, n)), jnp.eye(n)], [-Minv_G, -Minv_N]])
    B = jnp.concatenate([jnp.zeros(n), Minv_e1])[:, None]
    C = jnp.zeros((1, 2 * n)).at[0, 0].set(1.0)
    return LinearModel(M_L, N_L, G_L, A, B, C)


def _rest_terms(plant: Plant):
    """``(M_L, N_L, G_L)`` at upright rest in closed form, eqs. (11)–(13): ``M_L = M(0)``;
    ``N_L`` the viscous terms (the Coriolis forces are quadratic in q̇); ``G_L = K + ∂g/∂q(0)``
    (`jflex.plant._plant.gravity_jacobian_at_rest`).
    The same numbers as the Jacobians of the general case, without differentiating the
    dynamics (a much smaller program inside a jitted rollout)."""
    n = plant.n_dof
    G_L = stiffness_matrix(plant) + gravity_jacobian_at_rest(plant)
    return mass_matrix(plant, jnp.zeros(n)), damping_matrix(plant), G_L


def ctrb(A, B) -> jnp.ndarray:
    """Controllability matrix ``[B, AB, …, A^{n-1}B]`` (eq. (16))."""
    n = A.shape[0]
    cols = [B]
    for _ in range(n - 1):
        cols.append(A @ cols[-1])
    return jnp.concatenate(cols, axis=1)


def obsv(A, C) -> jnp.ndarray:
    """Observability matrix ``[C; CA; …; CA^{n-1}]`` (the transpose of eq. (17))."""
    return ctrb(A.T, C.T).T


def matrix_rank(M, rtol: float = 1e-9) -> int:
    """Numerical rank after scaling each column to unit norm.

    Krylov matrices of this plant span many decades (the 639 rad/s mode raises ``A^k B`` by
    ~639² per power), so an unscaled SVD rank would call a controllable plant deficient.
    """
    M = np.asarray(M, dtype=float)
    norms = np.linalg.norm(M, axis=0)
    norms[norms == 0] = 1.0
    s = np.linalg.svd(M / norms, compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s.size else 0


def damp(A):
    """Natural frequencies ω_n (rad/s) and damping ratios ζ of the eigenvalues of ``A``.

    Like ``control.damp``: for λ = σ ± jω_d, ``ω_n = |λ|`` and ``ζ = −σ/|λ|``; returned with the
    eigenvalues, sorted by ω_n ascending.
    """
    eigs = np.linalg.eigvals(np.asarray(A, dtype=float))
    order = np.lexsort((eigs.imag, np.abs(eigs)))
    eigs = eigs[order]
    wn = np.abs(eigs)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(wn > 0, -eigs.real / np.where(wn > 0, wn, 1.0), -1.0)
    return wn, zeta, eigs


def oscillatory_modes(A, tol: float = 1e-9):
    """``(ω_n, ζ)`` of each complex-conjugate pair of ``A``, ω_n ascending (one entry a pair)."""
    wn, zeta, eigs = damp(A)
    keep = eigs.imag > tol * np.maximum(1.0, np.abs(eigs))
    return wn[keep], zeta[keep]


def to_statespace(model: LinearModel):
    """The linear model as a ``control.StateSpace`` (inputs: force; outputs: cart position)."""
    import control

    A = np.asarray(model.A)
    return control.ss(A, np.asarray(model.B), np.asarray(model.C), np.zeros((1, 1)))


linearize_jit = jax.jit(linearize)
"""`linearize` under ``jit``: the one compiled form that every eager caller uses, so that a design,
its modes and its report see the same bits (the compiled and op-by-op forms differ in the last
digit)."""


def check_stabilisable(A, B, what: str = "(A, B)", discrete: bool = False) -> None:
    """PBH test on every eigenvalue with Re λ ≥ 0 (with ``discrete``: |λ| ≥ 1); raises
    ``ValueError`` if one is uncontrollable."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError(f"{what} is not finite: a [plant] value is too large or too small for float64 "
                         f"arithmetic (e.g. a stiffness of 1e308); give the plant in SI units")
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(A, 2))
    for lam in np.linalg.eigvals(A):
        if (abs(lam) >= 1 - 1e-9) if discrete else (lam.real >= -1e-9 * scale):
            M = np.hstack([lam * np.eye(n) - A, B])
            s = np.linalg.svd(M / np.maximum(np.linalg.norm(M, axis=0), 1e-300), compute_uv=False)
            if s[-1] < 1e-10 * s[0] * np.sqrt(n):
                raise ValueError(f"{what} is not stabilisable: the mode at λ = {lam:.6g} cannot be "
                                 f"moved by the cart force; change the plant (e.g. a stiffness of 0 "
                                 f"decouples a link)")
