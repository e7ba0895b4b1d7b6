"""Differentiable, vmappable continuous-time Lyapunov and Riccati solvers, and ``lqr``.

Both solvers use only matrix products and inverses (Newton iterations on the matrix sign
function, with determinant scaling), so they run under ``jit`` and ``vmap`` on any device.
The Riccati solution is polished by Newton–Kleinman steps (each a Lyapunov solve) and is
differentiated implicitly: the reverse pass solves one Lyapunov equation with the closed-loop
matrix (``custom_vjp``) instead of unrolling the iterations.
"""

from __future__ import annotations


import jax
import jax.numpy as jnp
from jax import lax

_MAX_SIGN_ITERS = 100


def _sign_newton(Z, tol):
    """Matrix sign of Z by the scaled Newton iteration ``Z ← (cZ + (cZ)⁻¹)/2``."""
    n = Z.shape[0]

    def cond(state):
        _, it, err = state
        return (it < _MAX_SIGN_ITERS) & (err > tol)

    def body(state):
        Z, it, _ = state
        Zi = jnp.linalg.inv(Z)
        # determinant scaling while far from convergence, then plain Newton
        _, logdet = jnp.linalg.slogdet(Z)
        c = jnp.where(it < 20, jnp.exp(-logdet / n), 1.0)
        Zn = 0.5 * (c * Z + Zi / c)
        err = jnp.linalg.norm(Zn - Z, 1) / jnp.maximum(jnp.linalg.norm(Zn, 1), 1e-300)
        return Zn, it + 1, err

    Z, _, _ = lax.while_loop(cond, body, (Z, 0, jnp.inf))
    return Z


def _lyap_sign(A, Q):
    """X with ``A X + X Aᵀ + Q = 0`` for Hurwitz A, by the sign function of [[Aᵀ, 0], [Q, −A]]."""
    n = A.shape[0]
    H = jnp.block([[A.T, jnp.zeros((n, n))], [Q, -A]])
    Z = _sign_newton(H, 1e-13)
    # sign(H) = [[-I, 0], [2X, I]]
    X = 0.5 * Z[n:, :n]
    return 0.5 * (X + X.T)


def solve_continuous_lyapunov(A, Q):
    """Solve ``A X + X Aᵀ + Q = 0`` for a Hurwitz (stable) ``A`` (as ``scipy`` with Q → −Q).

    One Newton refinement on the residual recovers digits lost by the sign iteration.
    """
    A = jnp.asarray(A, dtype=float)
    Q = jnp.asarray(Q, dtype=float)
    X = _lyap_sign(A, Q)
    resid = A @ X + X @ A.T + Q
    return X + _lyap_sign(A, resid)


def _care_forward(A, B, Q, R):
    n = A.shape[0]
    Rinv_Bt = jnp.linalg.solve(R, B.T)
    G = B @ Rinv_Bt
    G = 0.5 * (G + G.T)
    Qs = 0.5 * (Q + Q.T)
    H = jnp.block([[A, -G], [-Qs, -A.T]])
    Z = _sign_newton(H, 1e-12)
    # [Z12; Z22 + I] S = -[Z11 + I; Z21] (least squares, exact in exact arithmetic)
    lhs = jnp.concatenate([Z[:n, n:], Z[n:, n:] + jnp.eye(n)], axis=0)
    rhs = -jnp.concatenate([Z[:n, :n] + jnp.eye(n), Z[n:, :n]], axis=0)
    S = jnp.linalg.lstsq(lhs, rhs)[0]
    S = 0.5 * (S + S.T)

    def kleinman(S, _):
        Acl = A - G @ S
        # (A − GS)ᵀ S⁺ + S⁺ (A − GS) + S G S + Q = 0
        Sn = solve_continuous_lyapunov(Acl.T, S @ G @ S + Qs)
        return Sn, None

    S, _ = lax.scan(kleinman, S, None, length=2)
    return S


@jax.custom_vjp
def care(A, B, Q, R):
    """Stabilising solution S of ``AᵀS + SA − S B R⁻¹ Bᵀ S + Q = 0``.

    **Arguments:** ``A`` (n, n), ``B`` (n, m), ``Q`` (n, n) symmetric PSD, ``R`` (m, m) SPD.
    **Returns:** ``S`` (n, n), symmetric. Differentiable in all four (implicit function theorem).
    """
    return _care_forward(A, B, Q, R)


def _care_fwd(A, B, Q, R):
    S = _care_forward(A, B, Q, R)
    return S, (A, B, R, S)


def _care_bwd(res, S_bar):
    A, B, R, S = res
    Rinv = jnp.linalg.inv(R)
    Acl = A - B @ Rinv @ B.T @ S
    Sb = 0.5 * (S_bar + S_bar.T)
    # dS solves Aclᵀ dS + dS Acl + H = 0 with H = dAᵀS + S dA − S dG S + dQ; the adjoint
    # Y solves Acl Y + Y Aclᵀ + S̄ = 0, and ⟨S̄, dS⟩ = ⟨Y, H⟩.
    Y = solve_continuous_lyapunov(Acl, Sb)
    A_bar = 2.0 * S @ Y
    G_bar = -S @ Y @ S
    B_bar = 2.0 * G_bar @ B @ Rinv
    R_bar = -Rinv @ B.T @ G_bar @ B @ Rinv
    return A_bar, B_bar, Y, 0.5 * (R_bar + R_bar.T)


care.defvjp(_care_fwd, _care_bwd)


def lqr(A, B, Q, R):
    """Continuous-time LQR, returned as python-control does: ``(K, S, E)``.

    ``K = R⁻¹ Bᵀ S`` minimises ``∫ xᵀQx + uᵀRu dt`` under ``u = −Kx``; ``S`` solves the CARE;
    ``E`` are the closed-loop eigenvalues of ``A − BK`` (``E`` needs a CPU backend; use
    `lqr_gain` inside transformed code that runs elsewhere).
    """
    K, S = lqr_gain(A, B, Q, R)
    E = jnp.linalg.eigvals(jnp.asarray(A, dtype=float) - jnp.asarray(B, dtype=float) @ K)
    return K, S, E


def lqr_gain(A, B, Q, R):
    """``(K, S)`` of `lqr` without the eigenvalues: jit-, vmap- and grad-friendly on any device."""
    A = jnp.asarray(A, dtype=float)
    B = jnp.asarray(B, dtype=float)
    B = B[:, None] if B.ndim == 1 else B
    R = jnp.atleast_2d(jnp.asarray(R, dtype=float))
    Q = jnp.asarray(Q, dtype=float)
    S = care(A, B, Q, R)
    K = jnp.linalg.solve(R, B.T @ S)
    return K, S
