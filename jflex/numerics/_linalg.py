"""Small dense linear algebra written in plain array ops, for the inside of vmapped scans.

On XLA-CPU, ``jnp.linalg.solve`` and ``jax.scipy.linalg.expm`` call LAPACK kernels that, batched
by ``vmap`` inside a ``lax.scan``, run through a parallel batch map which was measured to
deadlock (jax 0.10.2, batch ≥ 16 on 2 cores) and is slow for tiny matrices anyway. These
versions use only elementwise ops and matrix products, so they vectorise over any batch and run
on any device.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import lax

# most squarings of the rollout's exponentials (`expm`, scaled by ‖A⁴‖^{1/4}):
# the paper's loop needs 1 at 1 ms and 2 at 2 ms; 40 covers matrices to ~10¹² (beyond, the
# exponential is NaN and the rollout reports itself diverged at its first step). The squarings
# run in a while loop: a batch pays those its worst member needs.
ROLLOUT_SQUARINGS = 40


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
    x = [None] * n           # back substitution by rows (no scatters: one kernel each)
    for k in reversed(range(n)):
        x[k] = (y[k] - sum(A[k, j] * x[j] for j in range(k + 1, n))) / A[k, k]
    x = jnp.stack(x)
    return x[:, 0] if vec else x


# Taylor coefficients 1/k! of the degree-18 polynomial of `_expm_raw`
_INV_FACT = [1.0]
for _k in range(1, 19):
    _INV_FACT.append(_INV_FACT[-1] / _k)


def _scaled_taylor(X, mul, max_squarings):
    """Scaling and squaring of the degree-18 Taylor polynomial, evaluated by Paterson–Stockmeyer
    (X², X³, X⁴ and a Horner scheme in X⁴: seven products, a plain Horner scheme needs
    seventeen), for an element ``X`` of a matrix algebra given as a tuple of blocks whose first
    block ``A`` sets the scaling, with its product ``mul``. The scaling uses
    ``α = max(‖A⁴‖^{1/4}, ‖A⁵‖^{1/5})`` (1-norms), not ‖A‖: for ``α/2^s ≤ 1`` the remainder is
    below ``Σ_{k>18} 1/k! ≤ 9·10⁻¹⁸`` (Al-Mohy & Higham 2009, Thm. 4.2), and a non-normal matrix
    (an observer's gains) needs far fewer squarings than its norm says. The powers of X/2^s are
    those of X scaled by exact powers of two. The s squarings run in a ``while_loop``: a matrix
    pays only the squarings it needs (a batch under ``vmap``: its largest). A matrix that needs
    more than ``max_squarings`` gives NaN (never a silently wrong exponential)."""
    norm = lambda M: jnp.max(jnp.sum(jnp.abs(M), axis=0))
    A = X[0]
    eye = (jnp.eye(A.shape[-1], dtype=A.dtype),) + tuple(jnp.zeros_like(B) for B in X[1:])
    P = [eye, X, mul(X, X)]
    P.append(mul(P[2], X))
    X4 = mul(P[2], P[2])
    alpha = jnp.maximum(norm(X4[0]) ** 0.25, norm(X4[0] @ A) ** 0.2)
    needed = jnp.ceil(jnp.log2(jnp.maximum(alpha, 1e-300)))
    s = jnp.clip(needed, 0, max_squarings)
    scale = jnp.exp2(-s)
    P = [tuple(B * scale**i for B in P[i]) for i in range(4)]
    X4 = tuple(B * scale**4 for B in X4)
    c = _INV_FACT

    def block(j):
        return tuple(sum(c[4 * j + i] * P[i][part] for i in range(4) if 4 * j + i <= 18)
                     for part in range(len(X)))

    E = block(4)
    for j in (3, 2, 1, 0):
        E = tuple(a + b for a, b in zip(block(j), mul(X4, E)))
    E = lax.while_loop(lambda c: c[0] < s, lambda c: (c[0] + 1, mul(c[1], c[1])), (jnp.zeros_like(s), E))[1]
    return tuple(jnp.where(needed > max_squarings, jnp.nan, B) for B in E)


def _expm_raw(A, max_squarings):
    """``e^A`` by `_scaled_taylor` on the matrix itself."""
    return _scaled_taylor((A,), lambda X, Y: (X[0] @ Y[0],), max_squarings)[0]


@partial(jax.custom_vjp, nondiff_argnums=(1,))
def _expm(A, max_squarings):
    return _expm_raw(A, max_squarings)


def _expm_fwd(A, max_squarings):
    return _expm_raw(A, max_squarings), A


def _frechet_raw(A, G, max_squarings):
    """The Fréchet derivative ``L(A, G)``: the upper right block of ``exp([[A, G], [0, A]])``, by
    `_scaled_taylor` on the pair (A, G) with the block matrix's structure kept — a product of
    two such matrices is three products of n × n blocks, not one of 2n × 2n (8 n³), and the
    scaling is that of A alone (L is linear in G: its size does not call for squarings)."""
    mul = lambda X, Y: (X[0] @ Y[0], X[0] @ Y[1] + X[1] @ Y[0])
    return _scaled_taylor((A, G), mul, max_squarings)[1]


def _expm_bwd(max_squarings, A, G):
    """``Ā = ∫₀¹ e^{sAᵀ} Ḡ e^{(1−s)Aᵀ} ds``: the Fréchet derivative at Aᵀ applied to the
    cotangent (`_frechet_raw`), after balancing Aᵀ (the same similarity on both blocks)."""
    d = balance(A.T)
    L = _frechet_raw(_similar(A.T, d), _similar(G, d), max_squarings)
    return (_similar_back(L, d),)


_expm.defvjp(_expm_fwd, _expm_bwd)


def expm(A, max_squarings: int = 60):
    """Matrix exponential by scaling and squaring of a degree-18 Taylor polynomial (products
    only: no LAPACK, so it vectorises under ``vmap``). Reverse-differentiable through a custom
    VJP (the block-triangular Fréchet formula), although its squarings are a ``while_loop``.
    NaN when the matrix needs more than ``max_squarings`` squarings."""
    return _expm(A, max_squarings)


def expm_balanced_forward(A, max_squarings: int = 60):
    """`expm_balanced` for forward-mode differentiation (``jvp``, ``jacfwd``): the scaling and
    squaring differentiated as it runs. `expm`'s custom VJP has no forward rule, and this form
    has no reverse one (its squarings are a ``while_loop``)."""
    d = balance(A)
    return _similar_back(_expm_raw(_similar(A, d), max_squarings), d)


def balance(A, sweeps: int = 12):
    """Diagonal ``d`` (powers of two) such that ``diag(d)⁻¹ A diag(d)`` has rows and columns of
    comparable norm (Osborne's balancing, all indices per sweep). Exact in floating point, so
    ``e^A = D e^{D⁻¹AD} D⁻¹`` loses nothing, and piecewise constant (no gradient)."""
    A = lax.stop_gradient(A)
    n = A.shape[-1]
    off = 1.0 - jnp.eye(n)

    def sweep(_, d):
        B = _similar(A, d)
        c = jnp.sum(jnp.abs(B) * off, axis=0)
        r = jnp.sum(jnp.abs(B) * off, axis=1)
        ok = (c > 0) & (r > 0)
        f = jnp.exp2(jnp.round(0.5 * jnp.log2(jnp.where(ok, r, 1.0) / jnp.where(ok, c, 1.0))))
        return d * f

    return lax.fori_loop(0, sweeps, sweep, jnp.ones(n, dtype=A.dtype))


def _similar(M, d):
    """``diag(d)⁻¹ M diag(d)``."""
    return M * (1.0 / d)[:, None] * d[None, :]


def _similar_back(M, d):
    """``diag(d) M diag(d)⁻¹``, the inverse of `_similar`."""
    return M * d[:, None] * (1.0 / d)[None, :]


def expm_balanced(A, **kw):
    """`expm` after `balance`: accurate for badly scaled matrices (an observer's gains next to
    the plant's states make ‖A‖ large and the squarings amplify rounding)."""
    d = balance(A)
    return _similar_back(expm(_similar(A, d), **kw), d)



@jax.custom_jvp
def matvec(Mt, v):
    """``M @ v`` from ``Mt = Mᵀ``, as a sum of the columns of M (the rows of Mt, contiguous):
    elementwise under ``vmap``, so XLA fuses it with the arithmetic around it (a batched
    ``dot`` of tiny matrices is a separate, slower kernel). Its derivative is written with
    ``dot``, whose transpose is a ``dot`` again: the transpose of the column sums would be a
    chain of pads (measured several times slower in the backward pass)."""
    return sum(Mt[j] * v[j] for j in range(Mt.shape[0]))


@matvec.defjvp
def _matvec_jvp(primals, tangents):
    (Mt, v), (dMt, dv) = primals, tangents
    return matvec(Mt, v), jnp.dot(dv, Mt) + jnp.dot(v, dMt)


@jax.custom_jvp
def dot(a, v):
    """``a @ v`` for vectors, written out (see `matvec`); its derivative is a product and a sum
    (the transpose of the written-out sum is one pad per term)."""
    return sum(a[j] * v[j] for j in range(a.shape[0]))


@dot.defjvp
def _dot_jvp(primals, tangents):
    (a, v), (da, dv) = primals, tangents
    return dot(a, v), jnp.sum(da * v) + jnp.sum(a * dv)
