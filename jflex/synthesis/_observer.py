"""Reduced-order (Gopinath) observer that measures the cart position only.

The state is partitioned as ``x = (x_m, x_u)`` with ``x_m = y`` the measured cart position and
``x_u`` the n−1 unmeasured states. With ``A = [[A11, A12], [A21, A22]]``, ``B = [B1; B2]``, the
estimate is ``x̂_u = L y + w`` with

    ẇ = F w + G y + H u,   F = A22 − L A12,   G = F L + A21 − L A11,   H = B2 − L B1,

so that the estimation error ``e = x_u − x̂_u`` obeys ``ė = F e``. L places the eigenvalues of F
(pole placement on the dual pair ``(A22ᵀ, A12ᵀ)``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ._place import place


class Observer(NamedTuple):
    """Reduced-order observer matrices (the measured state is the first one).

    ``L`` (n−1,), ``F`` (n−1, n−1), ``G`` (n−1,), ``H`` (n−1,).
    """

    L: jnp.ndarray
    F: jnp.ndarray
    G: jnp.ndarray
    H: jnp.ndarray


def reduced_order_observer(A, B, poles) -> Observer:
    """Design the Gopinath observer for ``y = x[0]`` with error poles ``poles`` (n−1 values)."""
    A = jnp.asarray(A, dtype=float)
    B = jnp.asarray(B, dtype=float).reshape(A.shape[0])
    A11, A12 = A[0, 0], A[0:1, 1:]
    A21, A22 = A[1:, 0], A[1:, 1:]
    B1, B2 = B[0], B[1:]
    L = place(A22.T, A12.T, poles)[0]          # (n−1,)
    F = A22 - L[:, None] @ A12
    G = F @ L + A21 - L * A11
    H = B2 - L * B1
    return Observer(L, F, G, H)


def estimate(obs: Observer, y, w):
    """Full state estimate ``x̂ = (y, L y + w)``."""
    return jnp.concatenate([jnp.atleast_1d(y), obs.L * y + w])

