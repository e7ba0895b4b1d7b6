"""Small dense linear algebra written in plain array ops, for the inside of vmapped scans.

On XLA-CPU, ``jnp.linalg.solve`` and ``jax.scipy.linalg.expm`` call LAPACK kernels that, batched
by ``vmap`` inside a ``lax.scan``, run through a parallel batch map which was measured to
deadlock (jax 0.10.2, batch ≥ 16 on 2 cores) and is slow for tiny matrices anyway. These
versions use only elementwise ops and matrix products, so they vectorise over any batch and run
on any device.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax


def spd_solve(M, b):
    """Solve ``M x = b`` for a symmetric positive definite M (n, n); b (n,) or (n, k).

    Gaussian elimination without pivoting, unrolled over the n columns (n is static and small:
    the degrees of freedom of the plant). Without pivoting it is stable for SPD matrices.
    """
    n = M.shape[-1]
    vec = b.ndim == 1
    y = b[:, None] if vec else b
    A = M
    rows = jnp.arange(n)
    for k in range(n):
        f = jnp.where(rows > k, A[:, k] / A[k, k], 0.0)
        A = A - f[:, None] * A[k][None, :]
        y = y - f[:, None] * y[k][None, :]
    x = jnp.zeros_like(y)
    for k in reversed(range(n)):
        x = x.at[k].set((y[k] - A[k] @ x) / A[k, k])
    return x[:, 0] if vec else x


def expm(A, order: int = 14, max_squarings: int = 40):
    """Matrix exponential by scaling and squaring of a Taylor series (products only).

    ``A / 2^s`` is brought to 1-norm ≤ 1/2, where the order-14 Taylor remainder is below
    ``2^-15/15! ≈ 2·10⁻¹⁷``; the squarings are a fixed-length loop masked by s, so the
    function is reverse-differentiable and static in shape. A matrix that needs more than
    ``max_squarings`` gives NaN (never a silently wrong exponential).
    """
    n = A.shape[-1]
    nrm = jnp.max(jnp.sum(jnp.abs(A), axis=0))
    needed = jnp.ceil(jnp.log2(jnp.maximum(nrm, 1e-300) / 0.5))
    s = jnp.clip(needed, 0, max_squarings)
    X = A * jnp.exp2(-s)
    E = jnp.eye(n)
    term = jnp.eye(n)
    for k in range(1, order + 1):
        term = term @ X / k
        E = E + term
    E = lax.fori_loop(0, max_squarings, lambda i, E: jnp.where(i < s, E @ E, E), E)
    return jnp.where(needed > max_squarings, jnp.nan, E)


def balance(A, sweeps: int = 12):
    """Diagonal ``d`` (powers of two) such that ``diag(d)⁻¹ A diag(d)`` has rows and columns of
    comparable norm (Osborne's balancing, all indices per sweep). Exact in floating point, so
    ``e^A = D e^{D⁻¹AD} D⁻¹`` loses nothing, and piecewise constant (no gradient)."""
    A = lax.stop_gradient(A)
    n = A.shape[-1]
    off = 1.0 - jnp.eye(n)

    def sweep(_, d):
        B = A * (1.0 / d)[:, None] * d[None, :]
        c = jnp.sum(jnp.abs(B) * off, axis=0)
        r = jnp.sum(jnp.abs(B) * off, axis=1)
        ok = (c > 0) & (r > 0)
        f = jnp.exp2(jnp.round(0.5 * jnp.log2(jnp.where(ok, r, 1.0) / jnp.where(ok, c, 1.0))))
        return d * f

    return lax.fori_loop(0, sweeps, sweep, jnp.ones(n, dtype=A.dtype))


def expm_balanced(A, **kw):
    """`expm` after `balance`: accurate for badly scaled matrices (an observer's gains next to
    the plant's states make ‖A‖ large and the squarings amplify rounding)."""
    d = balance(A)
    return expm(A * (1.0 / d)[:, None] * d[None, :], **kw) * d[:, None] * (1.0 / d)[None, :]

