"""``care``, ``dare``, ``lqr`` and ``dlqr`` with python-control's signatures, on jflex's solvers."""

from __future__ import annotations

import warnings

import jax.numpy as jnp
import numpy as np

from ..synthesis._dlqr import checked_dare, dare_traced as _dare_traced
from ..synthesis._lqr import RESIDUAL_TOL, LqrError, care_traced as _care_traced, checked_care
from ._checks import check_method, check_shape, matrix, system_args, traced, with_integrators


def _inputs(A, B, Q, R, S, E, names):
    """The six matrices 2-D and checked (R defaults to I, S and E stay None when not given)."""
    As, Bs, Qs, Rs, Ss, Es = names
    A, B, Q = matrix(A), matrix(B), matrix(Q)
    R = np.eye(B.shape[1]) if R is None else matrix(R)
    n, m = A.shape[0], B.shape[1]
    if n == 0 or m == 0:
        raise ValueError(f"{As} is {A.shape[0]}×{A.shape[1]} and {Bs} {B.shape[0]}×{B.shape[1]}: a Riccati equation "
                         f"needs at least one state and one input")
    check_shape(A, n, n, square=True, name=As)
    check_shape(B, n, m, name=Bs)
    check_shape(Q, n, n, square=True, symmetric=True, name=Qs)
    check_shape(R, m, m, square=True, symmetric=True, name=Rs)
    S, E = matrix(S), matrix(E)
    if E is not None:
        check_shape(E, n, n, square=True, name=Es)
    if S is not None:
        check_shape(S, n, m, name=Ss)
    return A, B, Q, R, S, E


def _standard(A, B, Q, R, S, E, xp):
    """The equivalent standard problem ``(Â, B̃, Q̂, Ã)``: ``Ã = E⁻¹A``, ``B̃ = E⁻¹B`` (its solution
    is Y = EᵀXE), then the cross weight removed: ``Â = Ã − B̃R⁻¹Sᵀ``, ``Q̂ = Q − SR⁻¹Sᵀ``."""
    if E is not None:
        if not traced(E) and np.linalg.cond(E) > 1e12:
            raise LqrError(f"E is singular or nearly so (condition number {np.linalg.cond(E):.3g})")
        A, B = xp.linalg.solve(E, A), xp.linalg.solve(E, B)
    At, Qh = A, Q
    if S is not None:
        RiSt = xp.linalg.solve(R, S.T)
        A, Qh = A - B @ RiSt, Q - S @ RiSt
    return A, B, 0.5 * (Qh + Qh.T), At


def _unscaled(Y, E, xp):
    """X = E⁻ᵀ Y E⁻¹."""
    if E is None:
        return Y
    Ei = xp.linalg.inv(E)
    return Ei.T @ Y @ Ei


def _verified(residual, X, name):
    if not np.all(np.isfinite(X)) or residual > RESIDUAL_TOL:
        raise LqrError(f"{name}: the solution failed its check (relative residual {residual:.3g}, needs "
                       f"≤ {RESIDUAL_TOL:g})")


def care(A, B, Q, R=None, S=None, E=None, stabilizing=True, method=None,
         _As="A", _Bs="B", _Qs="Q", _Rs="R", _Ss="S", _Es="E"):
    """Continuous algebraic Riccati equation, as `control.care`: ``X, L, G = care(A, B, Q[, R, S, E])``
    solves ``AᵀXE + EᵀXA − (EᵀXB + S)R⁻¹(BᵀXE + Sᵀ) + Q = 0`` (E = I and S = 0 by default) for the
    stabilising X; ``G = R⁻¹(BᵀXE + Sᵀ)`` and ``L`` the eigenvalues of ``(A − BG, E)``.

    On arrays the answer is NumPy and checked (the Riccati residual, relative, at most
    ``jflex.RESIDUAL_TOL``, and a stable closed loop), else `jflex.LqrError`. Under ``jax.grad``,
    ``jit`` or ``vmap`` the same equation is solved by jflex's sign-function solver, differentiable
    in all six matrices (implicit differentiation), unchecked. ``method`` is python-control's
    (None, 'scipy', or 'slycot' when slycot is installed); jflex's solver is used for each.
    ``stabilizing=False`` raises ControlArgument, as python-control does without slycot.
    """
    check_method(method, stabilizing)
    A, B, Q, R, S, E = _inputs(A, B, Q, R, S, E, (_As, _Bs, _Qs, _Rs, _Ss, _Es))
    xp = jnp if traced(A, B, Q, R, S, E) else np
    Ah, Bt, Qh, At = _standard(A, B, Q, R, S, E, xp)
    Y = _care_traced(Ah, Bt, Qh, R) if xp is jnp else checked_care(Ah, Bt, Qh, R)
    G = xp.linalg.solve(R, Bt.T @ Y + (0.0 if S is None else S.T))
    X, L = _unscaled(Y, E, xp), xp.linalg.eigvals(At - Bt @ G)
    if xp is np:
        Ee, Se = (np.eye(A.shape[0]) if E is None else E), (np.zeros(B.shape) if S is None else S)
        terms = (A.T @ X @ Ee, Ee.T @ X @ A, -(Ee.T @ X @ B + Se) @ G, Q)
        _verified(np.linalg.norm(sum(terms)) / max(sum(np.linalg.norm(t) for t in terms), 1e-300), X, "care")
    return X, L, G


def dare(A, B, Q, R, S=None, E=None, stabilizing=True, method=None,
         _As="A", _Bs="B", _Qs="Q", _Rs="R", _Ss="S", _Es="E"):
    """Discrete algebraic Riccati equation, as `control.dare`: ``X, L, G = dare(A, B, Q, R[, S, E])``
    solves ``AᵀXA − EᵀXE − (AᵀXB + S)(BᵀXB + R)⁻¹(BᵀXA + Sᵀ) + Q = 0`` for the stabilising X;
    ``G = (BᵀXB + R)⁻¹(BᵀXA + Sᵀ)``, ``L`` the eigenvalues of ``(A − BG, E)``.

    Checked on arrays (residual and spectral radius < 1, else `jflex.LqrError`); differentiable
    under ``jax.grad`` (jflex's doubling solver, implicit adjoint), as `care`.
    """
    check_method(method, stabilizing)
    A, B, Q, R, S, E = _inputs(A, B, Q, R, S, E, (_As, _Bs, _Qs, _Rs, _Ss, _Es))
    xp = jnp if traced(A, B, Q, R, S, E) else np
    Ah, Bt, Qh, At = _standard(A, B, Q, R, S, E, xp)
    Y = _dare_traced(Ah, Bt, Qh, R) if xp is jnp else checked_dare(Ah, Bt, Qh, R, "dare")
    G = xp.linalg.solve(Bt.T @ Y @ Bt + R, Bt.T @ Y @ At + (0.0 if S is None else S.T))
    X, L = _unscaled(Y, E, xp), xp.linalg.eigvals(At - Bt @ G)
    if xp is np:
        Ee, Se = (np.eye(A.shape[0]) if E is None else E), (np.zeros(B.shape) if S is None else S)
        terms = (A.T @ X @ A, -Ee.T @ X @ Ee, -(A.T @ X @ B + Se) @ G, Q)
        _verified(np.linalg.norm(sum(terms)) / max(sum(np.linalg.norm(t) for t in terms), 1e-300), X, "dare")
    return X, L, G


def _warn_indefinite(Q, R, N, name):
    """A UserWarning when the cost ``[[Q, N], [Nᵀ, R]]`` is not positive semi-definite (then it is
    unbounded below for some inputs, and the Riccati solution, if any, is not an optimum)."""
    if N is None or traced(Q, R, N) or Q.shape[0] != N.shape[0] or R.shape[0] != N.shape[1]:
        return
    W = np.block([[Q, N], [N.T, R]])
    lo = np.linalg.eigvalsh(0.5 * (W + W.T)).min()
    if lo < -1e-10 * max(np.abs(W).max(), 1.0):
        warnings.warn(f"{name}: [[Q, N], [Nᵀ, R]] is not positive semi-definite (smallest eigenvalue "
                      f"{lo:.3g}): the cost is unbounded below", UserWarning, stacklevel=3)


def lqr(*args, **kwargs):
    """Continuous-time LQR, as `control.lqr`: ``K, S, E = lqr(A, B, Q, R[, N])`` or
    ``lqr(sys, Q, R[, N])``, with ``method=`` and ``integral_action=``; a discrete-time ``sys``
    goes to `dlqr`, as in python-control. Solved and checked by `care`; differentiable under
    ``jax.grad`` when the matrices are arrays."""
    from control import LTI, isdtime

    if args and isinstance(args[0], LTI) and isdtime(args[0], strict=True):
        return dlqr(*args, **kwargs)
    A, B, Q, R, N = system_args(args, discrete=False)
    method = kwargs.pop("method", None)
    A, B = with_integrators(A, B, kwargs.pop("integral_action", None), discrete=False)
    if kwargs:
        raise TypeError("unrecognized keywords: ", str(kwargs))
    _warn_indefinite(Q, R, N, "lqr")
    X, L, G = care(A, B, Q, R, N, None, method=method, _Ss="N")
    return G, X, L


def dlqr(*args, **kwargs):
    """Discrete-time LQR, as `control.dlqr`: ``K, S, E = dlqr(A, B, Q, R[, N])`` or
    ``dlqr(dsys, Q, R[, N])`` (``dsys.dt`` not 0), with ``method=`` and ``integral_action=``.
    Solved and checked by `dare`; differentiable under ``jax.grad``."""
    A, B, Q, R, N = system_args(args, discrete=True)
    method = kwargs.pop("method", None)
    A, B = with_integrators(A, B, kwargs.pop("integral_action", None), discrete=True)
    if kwargs:
        raise TypeError("unrecognized keywords: ", str(kwargs))
    _warn_indefinite(Q, R, N, "dlqr")
    X, L, G = dare(A, B, Q, R, N, method=method, _Ss="N")
    return G, X, L
