"""Differentiable, vmappable continuous-time Lyapunov and Riccati solvers, and ``lqr``.

Both solvers use only matrix products and inverses (Newton iterations on the matrix sign
function, with determinant scaling), so they run under ``jit`` and ``vmap`` on any device.
The Riccati solution is polished by Newton–Kleinman steps (each a Lyapunov solve) and is
differentiated implicitly: the reverse pass solves one Lyapunov equation with the closed-loop
matrix (``custom_vjp``) instead of unrolling the iterations.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..plant._linear import check_stabilisable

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


def care(A, B, Q, R):
    """Stabilising solution S of ``AᵀS + SA − S B R⁻¹ Bᵀ S + Q = 0``.

    **Arguments:** ``A`` (n, n), ``B`` (n, m), ``Q`` (n, n) symmetric PSD, ``R`` (m, m) SPD;
    called on arrays they are checked first (`LqrError`, a ValueError naming the argument).
    **Returns:** ``S`` (n, n), symmetric. Differentiable in all four (implicit function theorem);
    unchecked (see `riccati_check`). `lqr` is the checked solve.
    """
    if not any(isinstance(v, jax.core.Tracer) for v in (A, B, Q, R)):
        A, B, Q, R = _lqr_inputs(A, B, Q, R, "care")
    return care_traced(*as_problem(A, B, Q, R))


@jax.custom_vjp
def care_traced(A, B, Q, R):
    """`care` without the checks: the differentiable solve (``custom_vjp``)."""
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


care_traced.defvjp(_care_fwd, _care_bwd)


class LqrError(ValueError):
    """An LQR problem refused (bad weights, not stabilisable) or a solution that failed its
    checks (Riccati residual, closed-loop stability, finiteness) with every solver tried."""


# a solution is accepted when the Riccati residual is below this, relative to the size of its
# terms: five digits of the equation. The paper's design meets it at 4e-14; a 20-link beam with
# Q = "auto" (modes left unweighted, closed-loop Re λ ≈ −5e-5) at 4e-6; a 40-link one at no
# better than 0.18 with any solver here, and is refused.
RESIDUAL_TOL = 1e-5


def riccati_check(A, B, Q, R, S) -> tuple[float, float]:
    """``(relative residual, largest Re λ(A − B R⁻¹BᵀS))`` of a CARE solution, in NumPy.

    The residual ‖AᵀS + SA − SGS + Q‖_F is divided by ‖AᵀS‖ + ‖SA‖ + ‖SGS‖ + ‖Q‖ (G = BR⁻¹Bᵀ);
    NaN or inf anywhere gives an infinite residual."""
    A, B, Q, R, S = (np.asarray(v, dtype=float) for v in (A, B, Q, R, S))
    if not np.all(np.isfinite(S)):
        return float("inf"), float("inf")
    G = B @ np.linalg.solve(R, B.T)
    terms = (A.T @ S, S @ A, -S @ G @ S, Q)
    scale = sum(np.linalg.norm(t) for t in terms)
    res = float(np.linalg.norm(sum(terms)) / max(scale, 1e-300))
    return res, float(np.max(np.linalg.eigvals(A - G @ S).real))


def riccati_accepted(A, B, Q, R, S) -> bool:
    """`riccati_check` passed: relative residual ≤ `RESIDUAL_TOL` and A − BK stable."""
    res, re_max = riccati_check(A, B, Q, R, S)
    return res <= RESIDUAL_TOL and re_max < 0


def _schur_care(A, B, Q, R):
    """SciPy's Schur-vector solver (Laub; balanced), for what the sign function cannot do."""
    import scipy.linalg

    # SciPy's warnings (a perturbed Hamiltonian, an ill-conditioned solve) say nothing the
    # check of the answer does not say in its one line
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        return np.full(A.shape, np.nan)


def _newton_refined(A, B, Q, R, S, steps: int = 6):
    """Newton–Kleinman steps from a stabilising ``S`` (Bartels–Stewart Lyapunov solves in SciPy),
    stopping at the first that does not stabilise; the iterate of smallest residual (``S`` itself
    when no step helps: in floating point an ill-conditioned problem can make them worse)."""
    import scipy.linalg

    G = B @ np.linalg.solve(R, B.T)
    best, best_res = S, riccati_check(A, B, Q, R, S)[0]
    for _ in range(steps):
        Acl = A - G @ S
        if not np.all(np.isfinite(S)) or np.max(np.linalg.eigvals(Acl).real) >= 0:
            break
        with warnings.catch_warnings():      # (a perturbed solve: the residual check judges it)
            warnings.simplefilter("ignore")
            S = scipy.linalg.solve_continuous_lyapunov(Acl.T, -(S @ G @ S + Q))
        S = 0.5 * (S + S.T)
        res, re_max = riccati_check(A, B, Q, R, S)
        if res < best_res and re_max < 0:
            best, best_res = S, res
    return best


def checked_care(A, B, Q, R):
    """Of the sign-function solution, SciPy's Schur solution and their Newton polishes, the one
    of smallest residual that passes the checks; `LqrError` (naming the best residual) if none."""
    cands = []
    for S in (np.asarray(_lqr_gain_jit(A, B, Q, R)[1]), _schur_care(A, B, Q, R)):
        cands += [S, _newton_refined(A, B, Q, R, S)]
    checked = [(riccati_check(A, B, Q, R, S), i) for i, S in enumerate(cands)]
    good = [(res, i) for (res, re_max), i in checked if res <= RESIDUAL_TOL and re_max < 0]
    if good:
        return cands[min(good)[1]]
    (res, re_max), _ = min(checked)
    raise LqrError(f"lqr: no solver met the checks (best Riccati residual {res:.3g} relative, needs "
                   f"≤ {RESIDUAL_TOL:g}; its largest closed-loop Re λ {re_max:.3g}, needs < 0): the "
                   f"problem is too ill-conditioned (a nearly uncontrollable unstable mode, or Q, R "
                   f"spanning too many decades)")


def _lqr_inputs(A, B, Q, R, who: str = "lqr"):
    """The four matrices as float64 NumPy arrays, shapes and values checked (`LqrError`)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))       # a scalar is a 1-state system
    B = np.asarray(B, dtype=float)
    B = B[:, None] if B.ndim == 1 else np.atleast_2d(B)
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    R = np.atleast_2d(np.asarray(R, dtype=float))
    n = A.shape[0] if A.ndim == 2 else -1
    m = B.shape[1] if B.ndim == 2 else -1
    for name, M, shape in (("A", A, (n, n)), ("B", B, (n, m)), ("Q", Q, (n, n)), ("R", R, (m, m))):
        if n < 1 or M.shape != shape:
            raise LqrError(f"{who}: {name} has shape {M.shape}, expected {shape if n >= 1 else 'a square A'}")
        if not np.all(np.isfinite(M)):
            raise LqrError(f"{who}: {name} contains NaN or inf")
    for name, M, definite in (("Q", Q, False), ("R", R, True)):
        if not np.allclose(M, M.T, rtol=1e-10, atol=1e-300):
            raise LqrError(f"{who}: {name} is not symmetric")
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        if (eig.min() <= 0) if definite else (eig.min() < -1e-10 * max(1.0, abs(eig).max())):
            raise LqrError(f"{who}: {name} is not positive {'definite' if definite else 'semi-definite'} "
                           f"(smallest eigenvalue {eig.min():.3g})")
    return A, B, Q, R


def call_args(args, name: str = "lqr", discrete: bool = False):
    """``(A, B, Q, R, N)`` of python-control's call forms ``name(A, B, Q, R[, N])`` and
    ``name(sys, Q, R[, N])`` (``sys`` anything with ``A`` and ``B``, e.g. a `control.StateSpace`;
    its time base must suit: continuous for lqr, discrete or unspecified for dlqr)."""
    if args and hasattr(args[0], "A") and hasattr(args[0], "B"):
        sys = args[0]
        dt = getattr(sys, "dt", None)
        if not discrete and dt not in (None, 0, False):
            raise LqrError(f"lqr: the system is discrete-time (dt = {sys.dt}); lqr is the continuous-time "
                           f"regulator (python-control's dlqr solves the discrete one)")
        if discrete and dt in (0, False):
            raise LqrError("dlqr: the system is continuous-time (dt = 0); dlqr needs a discrete one (or use lqr)")
        args = (sys.A, sys.B, *args[1:])
    if len(args) not in (4, 5):
        raise LqrError(f"{name}: not enough input arguments ({len(args)}): {name}(A, B, Q, R[, N]) or "
                       f"{name}(sys, Q, R[, N])" if len(args) < 4 else f"{name}: too many input arguments ({len(args)})")
    return (*args[:4], args[4] if len(args) == 5 else None)


def cross_weight(N, B, Q, R, name: str):
    """``N`` as a (states × inputs) float array, checked: finite, of B's shape, and
    ``[[Q, N], [Nᵀ, R]]`` positive semi-definite (else the cost is unbounded below); None stays None."""
    if N is None:
        return None
    N = np.asarray(N, dtype=float).reshape(B.shape) if np.size(N) == B.size else np.asarray(N, dtype=float)
    if N.shape != B.shape or not np.all(np.isfinite(N)):
        raise LqrError(f"{name}: N has shape {N.shape}, expected {B.shape} (states × inputs), finite")
    if np.linalg.eigvalsh(np.block([[Q, N], [N.T, R]])).min() < -1e-10 * max(1.0, np.abs(Q).max()):
        raise LqrError(f"{name}: [[Q, N], [Nᵀ, R]] is not positive semi-definite: the cost is unbounded below")
    return N


def _without_cross_weight(A, B, Q, R, N):
    """The equivalent problem without ``N``: ``A − BR⁻¹Nᵀ`` and ``Q − NR⁻¹Nᵀ`` (xp: NumPy or jnp)."""
    xp = jnp if any(isinstance(v, jax.Array) for v in (A, B, Q, R, N)) else np
    RiNt = xp.linalg.solve(R, N.T)
    return A - B @ RiNt, Q - N @ RiNt


def lqr(*args):
    """Continuous-time LQR, called and returned as python-control does: ``lqr(A, B, Q, R[, N])``
    or ``lqr(sys, Q, R[, N])`` → ``(K, S, E)``.

    ``K = R⁻¹(BᵀS + Nᵀ)`` minimises ``∫ xᵀQx + uᵀRu + 2xᵀNu dt`` under ``u = −Kx``; ``S`` solves
    the CARE; ``E`` are the closed-loop eigenvalues of ``A − BK``.

    Called on arrays (not under ``jit``/``grad``), the inputs are checked and so is the result:
    the Riccati residual (`RESIDUAL_TOL`, relative) and the stability of ``A − BK``. The
    sign-function solution, SciPy's Schur solution and a Newton polish of each are checked and
    the passing one of smallest residual is returned; if none passes, `LqrError` says so. Under a
    transformation the result is `lqr_gain`'s, unchecked (check it after, with `riccati_check`).
    """
    A, B, Q, R, N = call_args(args)
    if any(isinstance(v, jax.core.Tracer) for v in (A, B, Q, R, N)):
        K, S = lqr_gain(A, B, Q, R, N)
        return K, S, jnp.linalg.eigvals(jnp.asarray(A, dtype=float) - jnp.asarray(B, dtype=float) @ K)
    A, B, Q, R = _lqr_inputs(A, B, Q, R)
    N = cross_weight(N, B, Q, R, "lqr")
    try:
        check_stabilisable(A, B, "lqr: (A, B)")
    except ValueError as e:
        raise LqrError(str(e)) from None
    Ab, Qb = (A, Q) if N is None else _without_cross_weight(A, B, Q, R, N)
    S = checked_care(Ab, B, 0.5 * (Qb + Qb.T), R)
    K = np.linalg.solve(R, B.T @ S + (0 if N is None else N.T))
    return jnp.asarray(K), jnp.asarray(S), jnp.asarray(np.linalg.eigvals(A - B @ K))


def as_problem(A, B, Q, R):
    """The four matrices as float jax arrays, B a column when given as a vector, R at least 2-D
    (for the traced solvers; no checks)."""
    B = jnp.asarray(B, dtype=float)
    B = B[:, None] if B.ndim == 1 else B
    return (jnp.asarray(A, dtype=float), B, jnp.asarray(Q, dtype=float),
            jnp.atleast_2d(jnp.asarray(R, dtype=float)))


def lqr_gain(A, B, Q, R, N=None):
    """``(K, S)`` of `lqr` without the eigenvalues and without the checks: jit-, vmap- and
    grad-friendly on any device (the design chain's solver; see `riccati_check`)."""
    A, B, Q, R = as_problem(A, B, Q, R)
    if N is None:
        S = care_traced(A, B, Q, R)
        return jnp.linalg.solve(R, B.T @ S), S
    N = jnp.asarray(N, dtype=float).reshape(B.shape)
    Ab, Qb = _without_cross_weight(A, B, Q, R, N)
    S = care_traced(Ab, B, 0.5 * (Qb + Qb.T), R)
    return jnp.linalg.solve(R, B.T @ S + N.T), S


_lqr_gain_jit = jax.jit(lqr_gain)
