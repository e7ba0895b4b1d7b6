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
    """State-feedback gain K placing the eigenvalues of ``A − BK`` at ``poles``.

    **Arguments:** ``A`` (n, n), ``B`` (n, m), ``poles`` (n,) complex, closed under conjugation
    (check with `validate_poles` before tracing).
    **Returns:** ``K`` of shape (m, n), as ``control.place`` returns it.

    One input (m = 1): the resolvent conditions above, differentiable and vmappable; repeated
    poles and poles at eigenvalues of A are accepted. Several inputs: the placement is not
    unique; K is the one of best-conditioned closed-loop eigenvectors among SciPy's Tits–Yang and
    Kautsky–Nichols–Van Dooren solutions (``scipy.signal.place_poles``), not differentiable and
    refused under a JAX transformation. Called outside a trace, every placement is verified
    (`check_placement`) and one that misses raises ``ValueError``.
    """
    if not any(isinstance(v, jax.core.Tracer) for v in (A, B, poles)):
        A, B = checked_matrices(A, B)
        poles = validate_poles(poles, A.shape[0])
        if B.shape[1] > 1:
            K = _place_mimo(A, B, poles)
            check_placement(A, B, K, poles)
            return jnp.asarray(K)
    elif jnp.ndim(B) == 2 and jnp.shape(B)[1] > 1:
        raise ValueError("place: a placement with several inputs is not unique and is not differentiable; "
                         "call it on arrays, outside jit/grad/vmap")
    A = jnp.asarray(A, dtype=float)
    B = jnp.asarray(B, dtype=float).reshape(A.shape[0], 1)
    K = _place_siso(A, B, jnp.asarray(poles, dtype=complex))
    if not isinstance(K, jax.core.Tracer):
        check_placement(A, B, K, poles)
    return K


def checked_matrices(A, B):
    """``A`` (n, n) and ``B`` (n, m) as finite float arrays (a 1-D B is one input); ``ValueError``
    naming the argument otherwise."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    A = np.atleast_2d(A)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"place: A has shape {A.shape}, expected a square (n, n) matrix")
    B = B.reshape(-1, 1) if B.ndim <= 1 else B
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise ValueError(f"place: B has shape {B.shape}, expected ({A.shape[0]}, m): one row per state")
    for name, M in (("A", A), ("B", B)):
        if not np.all(np.isfinite(M)):
            raise ValueError(f"place: {name} contains NaN or inf")
    return A, B


def _place_mimo(A, B, poles) -> np.ndarray:
    """The gain of best-conditioned eigenvectors among SciPy's YT and KNV0 placements."""
    import scipy.signal

    best, err = None, None
    for method in ("YT", "KNV0"):
        try:
            res = scipy.signal.place_poles(A, B, poles, method=method)
        except ValueError as e:
            err = e
            continue
        cond = np.linalg.cond(res.X)
        if np.all(np.isfinite(res.gain_matrix)) and (best is None or cond < best[0]):
            best = (cond, res.gain_matrix)
    if best is None:
        raise ValueError(f"pole placement failed: {err}")
    return _newton_polished(A, B, best[1], poles)


def _newton_polished(A, B, K, poles, steps: int = 3) -> np.ndarray:
    """K corrected by the smallest ``dK`` that moves each simple eigenvalue of ``A − BK`` onto its
    pole to first order (``dλ_i = −y_i B dK x_i``, y the left eigenvectors), while that helps:
    SciPy's iterations stop at 1e-7 of the poles on some systems, this at rounding. Left as it is
    when poles are repeated (their eigenvalues are not differentiable)."""
    p = np.asarray(poles, dtype=complex)
    scale = max(np.max(np.abs(p)), 1e-300)
    if np.min(np.abs(p[:, None] - p[None, :]) + np.eye(p.size) * scale) < 1e-6 * scale:
        return K

    def error(K):
        lam = np.linalg.eigvals(A - B @ K)
        return np.max([np.min(np.abs(lam - q)) for q in p]) / scale

    best, best_err = K, error(K)
    for _ in range(steps):
        lam, X = np.linalg.eig(A - B @ best)
        order = [int(np.argmin(np.abs(lam - q))) for q in p]
        if len(set(order)) < p.size:
            break
        Y = np.linalg.inv(X)
        rows = np.array([-np.kron(Y[j] @ B, X[:, j]) for j in order])          # over dK[a, b], a-major
        rhs = p - lam[order]
        dk = np.linalg.lstsq(np.vstack([rows.real, rows.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)[0]
        cand = best + dk.reshape(K.shape)
        err = error(cand)
        if not err < best_err:
            break
        best, best_err = cand, err
    return best


def _place_siso(A, B, poles):
    """The single-input gain (1, n) of the resolvent conditions (traceable)."""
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
    return jnp.linalg.solve(rows, rhs)[None, :]


# a placement is accepted when each wanted pole is met to this fraction of the poles' scale
PLACEMENT_TOL = 1e-6


def check_placement(A, B, K, poles) -> None:
    """Raise ``ValueError`` unless the eigenvalues of ``A − BK`` are the wanted poles, each within
    `PLACEMENT_TOL` of the poles' scale (the largest |pole|, or ‖A‖ when every pole is 0). A pole
    of multiplicity m is met by the centroid of the m eigenvalues nearest it: a Jordan block's
    eigenvalues scatter as ε^{1/m} under rounding, their mean does not."""
    A, B, K = np.asarray(A), np.asarray(B), np.asarray(K)
    p = np.asarray(poles, dtype=complex).ravel()
    if not np.all(np.isfinite(K)):
        raise ValueError("pole placement failed: the gain is not finite (is (A, B) controllable?)")
    got = np.linalg.eigvals(A - B @ K)
    scale = np.max(np.abs(p)) if np.any(p != 0) else max(np.linalg.norm(A, 2), 1.0)
    tol = PLACEMENT_TOL * scale
    left = list(got)
    for pole in _distinct(p, tol):
        m = int(np.sum(np.abs(p - pole) <= tol))
        near = sorted(range(len(left)), key=lambda j: abs(left[j] - pole))[:m]
        centre = np.mean([left[j] for j in near])
        if not abs(centre - pole) <= tol:
            raise ValueError(f"pole placement failed: wanted {pole:.6g} (×{m}), the eigenvalues of A − BK "
                             f"there are {[complex(left[j]) for j in near]}, off by {abs(centre - pole):.3g} "
                             f"(more than {PLACEMENT_TOL:g} of the poles' scale {scale:.3g}: is (A, B) "
                             f"controllable, or the placement ill-conditioned?)")
        left = [v for j, v in enumerate(left) if j not in near]


def _distinct(p, tol):
    out = []
    for x in p:
        if all(abs(x - y) > tol for y in out):
            out.append(x)
    return out
