"""Single-input pole placement in JAX (differentiable, vmappable).

For one input, ``A − BK`` has eigenvalue λ exactly when ``K (λI − A)⁻¹ B = −1`` (from
``det(sI − A + BK) = det(sI − A)(1 + K(sI − A)⁻¹B)``). Stacking that condition for n distinct
poles gives a linear system for K, taken in real and imaginary parts for conjugate pairs. It is
better conditioned than Ackermann's formula, which forms high powers of A.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np


def validate_poles(poles, n: int, name: str = "poles") -> np.ndarray:
    """Check a pole list for placement: count n, closed under conjugation, distinct, finite."""
    p = np.asarray(poles, dtype=complex).ravel()
    if p.size != n:
        raise ValueError(f"{name} has {p.size} values, expected {n} (one per state to place)")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} = {p.tolist()} contains non-finite values")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), rtol=1e-12, atol=1e-12):
        raise ValueError(f"{name} = {[str(x) for x in p]} is not closed under complex conjugation")
    d = np.abs(p[:, None] - p[None, :])
    d[np.diag_indices(p.size)] = np.inf
    if p.size > 1 and np.min(d) < 1e-9 * max(1.0, np.max(np.abs(p))):
        raise ValueError(f"{name} = {[str(x) for x in p]} has repeated values; use distinct poles")
    return p


def place(A, B, poles):
    """State-feedback gain K (1, n) placing the eigenvalues of ``A − BK`` at ``poles``.

    **Arguments:** ``A`` (n, n), ``B`` (n, 1) single input, ``poles`` (n,) complex, distinct,
    closed under conjugation (check with `validate_poles` before tracing).
    **Returns:** ``K`` of shape (1, n), as ``control.place`` returns it.
    """
    A = jnp.asarray(A, dtype=float)
    B = jnp.asarray(B, dtype=float).reshape(A.shape[0], 1)
    poles = jnp.asarray(poles, dtype=complex)
    n = A.shape[0]
    eye = jnp.eye(n)
    # v_i = (λ_i I − A)⁻¹ B, one solve per pole, batched; K v_i = −1
    lhs = poles[:, None, None] * eye[None] - A[None].astype(complex)
    rhs_b = jnp.broadcast_to(B[:, 0].astype(complex), (n, n))[..., None]
    V = jnp.linalg.solve(lhs, rhs_b)[..., 0]
    # A real pole gives one real equation. A pair λ, λ̄ gives K Re v = −1 (taken on the member
    # with Im λ > 0) and K Im v = 0 (taken on the member with Im λ < 0).
    im = jnp.imag(poles)
    rows = jnp.where((im < 0)[:, None], jnp.imag(V), jnp.real(V))
    rhs = jnp.where(im < 0, 0.0, -1.0)
    K = jnp.linalg.solve(rows, rhs)
    return K[None, :]
