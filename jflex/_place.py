"""Single-input pole placement in JAX (differentiable, vmappable).

For one input, ``det(sI − A + BK) = det(sI − A) (1 + K (sI − A)⁻¹ B)``, so ``A − BK`` has the
characteristic polynomial ``p(s) = Π (s − λ_i)`` of the wanted poles exactly when
``K (sI − A)⁻¹ B = p(s) / det(sI − A) − 1`` at n points ``s``. At a wanted pole the right-hand
side is −1 (the classical resolvent condition); a pole that is an eigenvalue of A, or that
repeats an earlier one, gives no equation there, so its point moves to the real axis beyond
every eigenvalue and pole, where the polynomial ratio is well defined. Real and imaginary parts
are taken for conjugate pairs. It is better conditioned than Ackermann's formula, which forms
high powers of A; `place` verifies the placed eigenvalues when it is not traced.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax


def validate_poles(poles, n: int, name: str = "poles") -> np.ndarray:
    """Check a pole list for placement: count n, closed under conjugation, finite."""
    p = np.asarray(poles, dtype=complex).ravel()
    if p.size != n:
        raise ValueError(f"{name} has {p.size} values, expected {n} (one per state to place)")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} = {p.tolist()} contains non-finite values")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), rtol=1e-12, atol=1e-12):
        raise ValueError(f"{name} = {[str(x) for x in p]} is not closed under complex conjugation")
    return p


def _points(A, poles):
    """``(s, moved)``: the poles themselves where they are safe; elsewhere (an eigenvalue of A,
    or a repeat of an earlier pole) distinct real points beyond every eigenvalue and pole."""
    n = A.shape[0]
    eig = lax.stop_gradient(jnp.linalg.eigvals(A))
    p = lax.stop_gradient(poles)
    scale = 1.0 + jnp.maximum(jnp.max(jnp.abs(eig)), jnp.max(jnp.abs(p)))
    near_eig = jnp.min(jnp.abs(p[:, None] - eig[None, :]), axis=1) < 1e-8 * scale
    earlier = jnp.tril(jnp.ones((n, n), dtype=bool), -1)
    repeat = jnp.any(earlier & (jnp.abs(p[:, None] - p[None, :]) < 1e-8 * scale), axis=1)
    moved = near_eig | repeat
    spare = (2.0 + jnp.arange(n)) * scale          # real, distinct, beyond every eigenvalue and pole
    return jnp.where(moved, spare.astype(complex), poles), moved


def place(A, B, poles):
    """State-feedback gain K (1, n) placing the eigenvalues of ``A − BK`` at ``poles``.

    **Arguments:** ``A`` (n, n), ``B`` (n, 1) single input, ``poles`` (n,) complex, closed under
    conjugation (check with `validate_poles` before tracing); repeated poles and poles at
    eigenvalues of A are accepted.
    **Returns:** ``K`` of shape (1, n), as ``control.place`` returns it. Called outside a trace,
    the placed eigenvalues are verified and a failure raises ``ValueError`` (an uncontrollable
    pair, or a placement too ill-conditioned to trust).
    """
    A = jnp.asarray(A, dtype=float)
    B = jnp.asarray(B, dtype=float).reshape(A.shape[0], 1)
    poles = jnp.asarray(poles, dtype=complex)
    n = A.shape[0]
    eye = jnp.eye(n)
    s, moved = _points(A, poles)
    # v_j = (s_j I − A)⁻¹ B, one solve per point, batched; K v_j = c_j
    lhs = s[:, None, None] * eye[None] - A[None].astype(complex)
    rhs_b = jnp.broadcast_to(B[:, 0].astype(complex), (n, n))[..., None]
    V = jnp.linalg.solve(lhs, rhs_b)[..., 0]
    ratio = jnp.prod(s[:, None] - poles[None, :], axis=1) / jnp.linalg.det(lhs)
    c = jnp.where(moved, ratio - 1.0, -1.0 + 0j)
    # A real point gives one real equation. A pair s, s̄ gives K Re v = Re c (taken on the member
    # with Im s > 0) and K Im v = Im c (taken on the member with Im s < 0).
    im = jnp.imag(s)
    rows = jnp.where((im < 0)[:, None], jnp.imag(V), jnp.real(V))
    rhs = jnp.where(im < 0, jnp.imag(c), jnp.real(c))
    K = jnp.linalg.solve(rows, rhs)[None, :]
    if not isinstance(K, jax.core.Tracer):
        check_placement(A, B, K, poles)
    return K


def check_placement(A, B, K, poles) -> None:
    """Raise ``ValueError`` unless the eigenvalues of ``A − BK`` are the wanted poles: each within
    a tolerance that grows as ε^{1/m} for a pole of multiplicity m (a Jordan block's
    eigenvalues move so under rounding)."""
    A, B, K = np.asarray(A), np.asarray(B), np.asarray(K)
    p = np.asarray(poles, dtype=complex)
    if not np.all(np.isfinite(K)):
        raise ValueError("pole placement failed: the gain is not finite (is (A, B) controllable?)")
    got = list(np.linalg.eigvals(A - B @ K))
    scale = 1.0 + max(np.max(np.abs(p)), np.linalg.norm(A, 2), np.linalg.norm(B @ K, 2))
    for pole in p:
        m = int(np.sum(np.abs(p - pole) < 1e-8 * scale))
        tol = 1e-7 ** (1.0 / m) * scale
        j = int(np.argmin(np.abs(np.asarray(got) - pole)))
        if not abs(got[j] - pole) <= tol:
            raise ValueError(f"pole placement failed: wanted {pole:.6g}, the closest eigenvalue of A − BK "
                             f"is {got[j]:.6g} (is (A, B) controllable, or the placement ill-conditioned?)")
        got.pop(j)
