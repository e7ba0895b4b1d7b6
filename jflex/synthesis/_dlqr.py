"""Discrete-time LQR: a differentiable, vmappable DARE solver (`dare`) and `dlqr`, called and
returned as python-control's ``dlqr``.

The forward solve is the structure-preserving doubling algorithm (Chu, Fan, Lin 2005): matrix
products and inverses only, quadratic convergence for a stabilisable and detectable problem.
The reverse pass is implicit: at the solution the DARE's derivative in S is the Stein operator
``X ↦ A_clᵀ X A_cl − X``, so one Stein solve (Smith's doubling) gives the adjoint, and the
cotangents of A, B, Q, R are the VJP of the DARE's residual at fixed S.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..plant._linear import check_stabilisable
from ._lqr import RESIDUAL_TOL, LqrError, _lqr_inputs, _without_cross_weight, as_problem, call_args, cross_weight

_MAX_DOUBLINGS = 64


def _doubling(A, G, H, tol):
    """SDA for ``X = AᵀX(I + GX)⁻¹A + H``: the limit of H_k."""
    n = A.shape[0]
    eye = jnp.eye(n)

    def cond(state):
        _, _, _, it, err = state
        return (it < _MAX_DOUBLINGS) & (err > tol)

    def body(state):
        A, G, H, it, _ = state
        W = eye + G @ H
        WiA = jnp.linalg.solve(W, A)
        WiG = jnp.linalg.solve(W, G)
        Hn = H + A.T @ H @ WiA
        Hn = 0.5 * (Hn + Hn.T)
        err = jnp.linalg.norm(Hn - H, 1) / jnp.maximum(jnp.linalg.norm(Hn, 1), 1e-300)
        Gn = G + A @ WiG @ A.T
        return A @ WiA, 0.5 * (Gn + Gn.T), Hn, it + 1, err

    _, _, H, _, _ = lax.while_loop(cond, body, (A, G, H, 0, jnp.inf))
    return H


def _residual(S, A, B, Q, R):
    """``AᵀSA − AᵀSB(R + BᵀSB)⁻¹BᵀSA + Q − S``."""
    BtSA = B.T @ S @ A
    return A.T @ S @ A - BtSA.T @ jnp.linalg.solve(R + B.T @ S @ B, BtSA) + Q - S


def _stein(Acl, C):
    """Y with ``Y − Acl Y Aclᵀ = C`` for ρ(Acl) < 1 (Smith's doubling)."""

    def cond(state):
        _, _, it, err = state
        return (it < _MAX_DOUBLINGS) & (err > 1e-15)

    def body(state):
        Y, Ak, it, _ = state
        Yn = Y + Ak @ Y @ Ak.T
        err = jnp.linalg.norm(Yn - Y, 1) / jnp.maximum(jnp.linalg.norm(Yn, 1), 1e-300)
        return Yn, Ak @ Ak, it + 1, err

    Y, _, _, _ = lax.while_loop(cond, body, (C, Acl, 0, jnp.inf))
    return Y


def dare(A, B, Q, R):
    """Stabilising solution S of ``S = AᵀSA − AᵀSB(R + BᵀSB)⁻¹BᵀSA + Q``.

    **Arguments:** ``A`` (n, n), ``B`` (n, m), ``Q`` (n, n) symmetric PSD, ``R`` (m, m) SPD;
    called on arrays they are checked first (`LqrError`, a ValueError naming the argument).
    **Returns:** ``S`` (n, n). Differentiable in all four (implicit function theorem);
    unchecked (see `dare_check`). `dlqr` is the checked solve.
    """
    if not any(isinstance(v, jax.core.Tracer) for v in (A, B, Q, R)):
        A, B, Q, R = _lqr_inputs(A, B, Q, R, "dare")
    return dare_traced(*as_problem(A, B, Q, R))


@jax.custom_vjp
def dare_traced(A, B, Q, R):
    """`dare` without the checks: the differentiable solve (``custom_vjp``)."""
    return _dare_forward(A, B, Q, R)


def _dare_forward(A, B, Q, R):
    G = B @ jnp.linalg.solve(R, B.T)
    return _doubling(A, 0.5 * (G + G.T), 0.5 * (Q + Q.T), 1e-14)


def _dare_fwd(A, B, Q, R):
    S = _dare_forward(A, B, Q, R)
    return S, (A, B, Q, R, S)


def _dare_bwd(res, S_bar):
    A, B, Q, R, S = res
    K = jnp.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    lam = _stein(A - B @ K, 0.5 * (S_bar + S_bar.T))
    _, vjp = jax.vjp(lambda A, B, Q, R: _residual(S, A, B, Q, R), A, B, Q, R)
    return vjp(lam)


dare_traced.defvjp(_dare_fwd, _dare_bwd)


def dlqr_gain(A, B, Q, R, N=None):
    """``(K, S)`` of `dlqr` without the eigenvalues and the checks: jit-, vmap- and grad-friendly."""
    A, B, Q, R = as_problem(A, B, Q, R)
    if N is None:
        S = dare_traced(A, B, Q, R)
        return jnp.linalg.solve(R + B.T @ S @ B, B.T @ S @ A), S
    N = jnp.asarray(N, dtype=float).reshape(B.shape)
    Ab, Qb = _without_cross_weight(A, B, Q, R, N)
    S = dare_traced(Ab, B, 0.5 * (Qb + Qb.T), R)
    return jnp.linalg.solve(R + B.T @ S @ B, B.T @ S @ Ab) + jnp.linalg.solve(R, N.T), S


_dlqr_gain_jit = jax.jit(dlqr_gain)


def dare_check(A, B, Q, R, S) -> tuple[float, float]:
    """``(relative residual, spectral radius of A − BK)`` of a DARE solution, in NumPy."""
    A, B, Q, R, S = (np.asarray(v, dtype=float) for v in (A, B, Q, R, S))
    if not np.all(np.isfinite(S)):
        return float("inf"), float("inf")
    M = R + B.T @ S @ B
    BtSA = B.T @ S @ A
    terms = (A.T @ S @ A, -BtSA.T @ np.linalg.solve(M, BtSA), Q, -S)
    res = float(np.linalg.norm(sum(terms)) / max(sum(np.linalg.norm(t) for t in terms), 1e-300))
    K = np.linalg.solve(M, BtSA)
    return res, float(np.max(np.abs(np.linalg.eigvals(A - B @ K))))


def dlqr(*args):
    """Discrete-time LQR as python-control's ``dlqr``: ``dlqr(A, B, Q, R[, N])`` or
    ``dlqr(sys, Q, R[, N])`` → ``(K, S, E)``; ``u[k] = −K x[k]`` minimises
    ``Σ xᵀQx + uᵀRu + 2xᵀNu``; ``E`` the eigenvalues of ``A − BK``.

    Called on arrays the result is checked (DARE residual ≤ `RESIDUAL_TOL` relative, ρ(A − BK) < 1),
    with SciPy's ``solve_discrete_are`` as the fallback; `LqrError` when neither passes. Under
    ``jit``/``grad`` it is `dlqr_gain`'s, unchecked.
    """
    A, B, Q, R, N = call_args(args, "dlqr", discrete=True)
    if any(isinstance(v, jax.core.Tracer) for v in (A, B, Q, R, N)):
        K, S = dlqr_gain(A, B, Q, R, N)
        return K, S, jnp.linalg.eigvals(jnp.asarray(A, dtype=float) - jnp.asarray(B, dtype=float) @ K)
    A, B, Q, R = _lqr_inputs(A, B, Q, R, "dlqr")
    N = cross_weight(N, B, Q, R, "dlqr")
    try:
        check_stabilisable(A, B, "dlqr: (A, B)", discrete=True)
    except ValueError as e:
        raise LqrError(str(e)) from None
    Ab, Qb = (A, Q) if N is None else _without_cross_weight(A, B, Q, R, N)
    S = checked_dare(Ab, B, Qb, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ Ab) + (0 if N is None else np.linalg.solve(R, N.T))
    return jnp.asarray(K), jnp.asarray(S), jnp.asarray(np.linalg.eigvals(A - B @ K))


def checked_dare(A, B, Q, R, name: str = "dlqr"):
    """Of the doubling solution and SciPy's, the one of smallest residual that passes
    `dare_check` (residual ≤ `RESIDUAL_TOL`, ρ(A − BK) < 1); `LqrError` naming the best if none."""
    cands = [np.asarray(_dlqr_gain_jit(A, B, Q, R)[1]), _scipy_dare(A, B, Q, R)]
    checked = [(dare_check(A, B, Q, R, S), i) for i, S in enumerate(cands)]
    good = [(res, i) for (res, rho), i in checked if res <= RESIDUAL_TOL and rho < 1]
    if not good:
        (res, rho), _ = min(checked)
        raise LqrError(f"{name}: no solver met the checks (best DARE residual {res:.3g} relative, needs "
                       f"≤ {RESIDUAL_TOL:g}; its closed-loop spectral radius {rho:.6g}, needs < 1)")
    return cands[min(good)[1]]


def _scipy_dare(A, B, Q, R):
    import scipy.linalg

    # SciPy's warnings (a perturbed Hamiltonian, an ill-conditioned solve) say nothing the
    # check of the answer does not say in its one line
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return scipy.linalg.solve_discrete_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        return np.full(A.shape, np.nan)
