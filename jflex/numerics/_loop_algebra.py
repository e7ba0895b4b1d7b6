"""The loop algebra that the rollouts, the sampled loop, the discrete design and the margins
share, written once.

- The held exponential: for ``ẋ = A x + V v`` over a step h with the input ``v`` a polynomial of
  the step's time, ``(e^{Ah}, h φ₁(Ah) V, …, h φ_k(Ah) V)`` from one exponential of
  ``[[Ah, Vh, 0 …], [0, 0, I, …], …, [0 …]]`` (`held_exponential`; k = 1 is the zero-order
  hold, ``h φ₁(Ah) V = ∫₀ʰ e^{As} ds V``), and its NumPy twin for k = 1
  (`held_exponential_np`).
- The reduced-order observer held over a period (`zoh_observer`, `zoh_observer_matrices`).
- The plant held over one period with the computation delay τ: ``x⁺ = Φ x + Γ₀ u + Γ₁ u₋``
  (`HeldPlant`, `held_plant`), and that plant augmented by the force still applied,
  ``(x, u₋)``, or ``(x, u₋, ξ)`` with the sampled integrator (`regulated_plant`).
- The observer-based digital loop from one sample to the next on ``(x, w, u₋)``: the law
  ``u = −K x̂ − K_u u₋`` with ``x̂ = (y, L y + w)`` (``u_x = −(K₀ + K₁L) e₁``, ``u_w = −K₁``),
  or ``u = −K x`` (`observer_feedback`, `sampled_loop`; the continuous loop's too), with ξ appended for integral action
  (`with_sampled_integral`). Each in NumPy or jax.numpy (``xp``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
import scipy.linalg

from ._linalg import ROLLOUT_SQUARINGS, expm_balanced


def _rollout_expm(M):
    return expm_balanced(M, max_squarings=ROLLOUT_SQUARINGS)


def held_exponential(A, V, h, order: int = 1, expm=_rollout_expm) -> tuple:
    """``(e^{Ah}, h φ₁(Ah) V, …, h φ_order(Ah) V)`` from one exponential (``expm``, by default
    the rollouts' balanced one) of the augmented matrix; ``h φ_j(Ah) V`` is the response over
    the step to the input ``(s/h)^{j−1} / (j−1)!`` along V. Traceable."""
    nx, m = A.shape[0], V.shape[1]
    z, eye = jnp.zeros((m, m)), jnp.eye(m)
    rows = [jnp.concatenate([A * h, V * h] + [jnp.zeros((nx, m))] * (order - 1), axis=1)]
    for j in range(1, order + 1):        # row j: I at block column j + 1, nothing in the last
        blocks = [jnp.zeros((m, nx))] + [eye if k == j + 1 else z for k in range(1, order + 1)]
        rows.append(jnp.concatenate(blocks, axis=1))
    X = expm(jnp.concatenate(rows, axis=0))
    return (X[:nx, :nx],) + tuple(X[:nx, nx + j * m:nx + (j + 1) * m] for j in range(order))


def held_exponential_np(A, V, h) -> tuple[np.ndarray, np.ndarray]:
    """`held_exponential` of order 1 in NumPy (SciPy's expm): ``(e^{Ah}, ∫₀ʰ e^{As} ds V)``,
    V and the second as columns."""
    A = np.asarray(A, float)
    nx = A.shape[0]
    V = np.asarray(V, float).reshape(nx, -1)
    X = scipy.linalg.expm(np.block([[A, V], [np.zeros((V.shape[1], nx + V.shape[1]))]]) * float(h))
    return X[:nx, :nx], X[:nx, nx:]


def zoh_observer(obs, period):
    """``(Φ, Γ_y, Γ_u)`` of the reduced-order observer ``ẇ = F w + G y + H u`` held over
    ``period`` (zero-order hold, exact): ``w⁺ = Φ w + Γ_y y + Γ_u u``. Traceable."""
    Phi, Gamma = held_exponential(obs.F, jnp.stack([obs.G, obs.H], axis=1), period)
    return Phi, Gamma[:, 0], Gamma[:, 1]


def zoh_observer_matrices(F, G, H, period: float):
    """`zoh_observer` in NumPy, on the observer's matrices: ``(Φ, Γ_y, Γ_u)``, the last two as
    columns."""
    m = np.shape(F)[0]
    Phi, Gamma = held_exponential_np(F, np.hstack([np.asarray(v, float).reshape(m, 1) for v in (G, H)]), period)
    return Phi, Gamma[:, :1], Gamma[:, 1:]


class HeldPlant(NamedTuple):
    """The plant sampled over one period with the delay: ``x⁺ = Phi x + G0 u + G1 u₋``."""

    Phi: jnp.ndarray
    G0: jnp.ndarray
    G1: jnp.ndarray


def held_plant(A, B, period, delay) -> HeldPlant:
    """`HeldPlant` of ``ẋ = A x + B u``: the new force acts over the last T − τ, the previous
    one over the first τ (traceable in the period and the delay)."""
    A = jnp.asarray(A, dtype=float)
    B = jnp.asarray(B, dtype=float).reshape(A.shape[0], 1)
    E_late, G_late = held_exponential(A, B, period - delay)
    E_early, G_early = held_exponential(A, B, delay)
    return HeldPlant(E_late @ E_early, G_late[:, 0], E_late @ G_early[:, 0])


def regulated_plant(hp: HeldPlant, period, integral: bool, xp=jnp):
    """``(Φ_a, Γ_a)`` of the regulator's state ``(x, u₋)``, or ``(x, u₋, ξ)`` with the sampled
    integrator ``ξ⁺ = ξ + T x₀`` (``xp`` NumPy or jax.numpy)."""
    nx = hp.Phi.shape[0]
    na = nx + 1 + integral
    Phi_a = xp.zeros((na, na), dtype=float)
    G_a = xp.zeros((na, 1), dtype=float)
    if xp is np:
        Phi_a[:nx, :nx], Phi_a[:nx, nx], G_a[:nx, 0], G_a[nx, 0] = hp.Phi, hp.G1, hp.G0, 1.0
        if integral:
            Phi_a[nx + 1, 0], Phi_a[nx + 1, nx + 1] = period, 1.0
        return Phi_a, G_a
    Phi_a = Phi_a.at[:nx, :nx].set(hp.Phi).at[:nx, nx].set(hp.G1)
    G_a = G_a.at[:nx, 0].set(hp.G0).at[nx, 0].set(1.0)
    if integral:
        Phi_a = Phi_a.at[nx + 1, 0].set(period).at[nx + 1, nx + 1].set(1.0)
    return Phi_a, G_a


def observer_feedback(K, L, e1):
    """``(u_x, u_w)`` of the observer-based law ``u = −K x̂``, ``x̂ = (y, L y + w)`` with y = e₁·x
    the cart's position: ``u = u_x·x + u_w·w``, ``u_x = −(K₀ + K₁L) e₁``, ``u_w = −K₁`` (NumPy or
    JAX arrays alike)."""
    return -(K[0] + K[1:] @ L) * e1, -K[1:]


class HeldObserver(NamedTuple):
    """The reduced-order observer at the samples: ``w⁺ = Phi w + Gy y + Gu u + H1 u₋``, its
    estimate ``x̂ = (y, L y + w)``."""

    Phi: jnp.ndarray
    Gy: jnp.ndarray
    Gu: jnp.ndarray
    H1: jnp.ndarray
    L: jnp.ndarray


def sampled_loop(hp: HeldPlant, obs: HeldObserver, K, Ku, observer: bool, xp=np):
    """The digital loop from one sample to the next on ``(x, w, u₋)``: the plant ``hp``, the
    observer ``obs`` and the law ``u = −K x̂ − K_u u₋`` (``observer``) or ``u = −K x``; vectors
    one-dimensional, ``xp`` NumPy or jax.numpy."""
    nx, m = hp.Phi.shape[0], obs.Phi.shape[0]
    e1 = xp.eye(1, nx)[0]
    if observer:
        Ux, Uw = observer_feedback(K, obs.L, e1)
    else:
        Ux, Uw = -K, xp.zeros(m)
    top = xp.concatenate([hp.Phi + xp.outer(hp.G0, Ux), xp.outer(hp.G0, Uw), (hp.G1 - hp.G0 * Ku)[:, None]], axis=1)
    mid = xp.concatenate([xp.outer(obs.Gy, e1) + xp.outer(obs.Gu, Ux), obs.Phi + xp.outer(obs.Gu, Uw),
                          (obs.H1 - obs.Gu * Ku)[:, None]], axis=1)
    bot = xp.concatenate([Ux, Uw, -xp.atleast_1d(Ku)])[None, :]
    return xp.concatenate([top, mid, bot], axis=0)


def with_sampled_integral(M, force, Ki, period, xp=np):
    """The sampled loop ``M`` on ``(x, w, u₋)`` with ξ appended (integral action): the force,
    entering each row along ``force``, gains ``−K_i ξ``, and ``ξ⁺ = ξ + T x₀`` (``M`` itself when
    ``Ki`` is None; ``xp`` NumPy or jax.numpy)."""
    if Ki is None:
        return M
    n = M.shape[0]
    row = xp.zeros((1, n + 1)).at[0, 0].set(period).at[0, n].set(1.0) if xp is not np else \
        np.eye(1, n + 1, n) + period * np.eye(1, n + 1, 0)
    return xp.concatenate([xp.concatenate([M, -Ki * force[:, None]], axis=1), row], axis=0)
