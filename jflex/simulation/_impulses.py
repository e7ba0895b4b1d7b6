"""The shaped step through the gain as impulses between grid points.

A shaper impulse ``i`` makes the piecewise-constant input ``u_s`` jump by ``ΔU_i = K₀ · move ·
A_i`` at ``t_i = k_i h + σ_i`` (σ ∈ [0, h)). Step ``k`` integrates ``u_s(k) = Σ_{k_i < k} ΔU_i``
exactly and adds each impulse inside it as its *kick* ``ΔU_i ∫_{σ_i}^{h} e^{L(h−s)} b ds``, so
results do not depend on where the grid falls, and they are differentiable in ``t_i``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import lax

from ..numerics._linalg import ROLLOUT_SQUARINGS, balance, expm
from ._reference import STEP, Reference


class Impulses(NamedTuple):
    """The impulses sorted by time: ``k`` the step holding each (a float of an integer),
    ``sigma`` (s) the offset inside it, ``dU`` (N) the jump of ``u_s``, ``kick`` (m, nz) the
    state it adds at the end of its step, ``u_after`` (N) ``u_s`` just after each."""

    k: jnp.ndarray
    sigma: jnp.ndarray
    dU: jnp.ndarray
    kick: jnp.ndarray
    u_after: jnp.ndarray


def _gamma_b(Lcl, b, taus, on_grid, h: float):
    """``∫₀^τ e^{Ls} ds b`` for each τ of ``taus``, from exponentials of the augmented matrix
    ``[[L, b], [0, 0]] τ``, balanced once for all τ (scaling by τ leaves the balance unchanged).
    The impulses ``on_grid`` (τ = h: the padding impulses at t = 0, or one on a grid point)
    share one exponential at h, their first derivative in τ kept (a shaper's times are
    differentiated). Which impulses are on the grid comes from the shared grid times, so under
    ``vmap`` over plants each impulse's branch is taken, not selected: the two-mode shaper
    padded to 27 impulses computes 9 exponentials, not 27."""
    nz = Lcl.shape[0]
    # b enters scaled by a power of two near 1/max|b| (the zero last row leaves its column
    # outside the balancing, and a large column would cost squarings)
    beta = jnp.exp2(jnp.round(jnp.log2(lax.stop_gradient(jnp.max(jnp.abs(b))) + 1e-300)))
    aug = jnp.pad(jnp.concatenate([Lcl, (b / beta)[:, None]], axis=1), ((0, 1), (0, 0)))
    d = balance(aug)
    aug_b = aug * (1.0 / d)[:, None] * d[None, :]
    back = beta * d[:nz] / d[nz]
    X_h = expm(aug_b * h, max_squarings=ROLLOUT_SQUARINGS)
    at_h, rate_h = X_h[:nz, nz] * back, (X_h[:nz] @ aug_b[:, nz]) * back    # γ(h), dγ/dτ(h)

    def one(tau_grid):
        tau, grid = tau_grid
        return lax.cond(grid, lambda t: at_h + (t - h) * rate_h,
                        lambda t: expm(aug_b * t, max_squarings=ROLLOUT_SQUARINGS)[:nz, nz] * back, tau)

    return lax.map(one, (taus, on_grid))


def shaped_step_impulses(reference: Reference, K0, Lcl, b, h: float, grid_times) -> Impulses:
    """The `Impulses` of ``reference`` (no jumps for a smooth reference) under gain ``K0``.

    ``grid_times`` are the impulse times that place them on the grid (the times themselves
    without their tangents, so that under vmap of a jvp the steps stay shared by the batch).
    """
    order = jnp.argsort(grid_times)
    A_i, t_i = reference.shaper.amplitudes[order], reference.shaper.times[order]
    dU = K0 * reference.move * A_i if reference.kind == STEP else jnp.zeros_like(A_i)
    k_i = jnp.floor(grid_times[order] / h + 1e-9)
    on_grid = grid_times[order] - k_i * h == 0
    sigma = t_i - k_i * h
    return Impulses(k_i, sigma, dU, dU[:, None] * _gamma_b(Lcl, b, h - sigma, on_grid, h), jnp.cumsum(dU))


def block_inputs(imp: Impulses, k0, block: int):
    """``(kicks (block, nz), dus (block,))``: the kicks and input jumps of steps ``k0 …
    k0 + block − 1``, scattered into per-step inputs."""
    rel = imp.k - k0
    inside = (rel >= 0) & (rel < block)
    at = jnp.clip(rel, 0, block - 1).astype(jnp.int32)
    kicks = jnp.zeros((block, imp.kick.shape[1])).at[at].add(jnp.where(inside[:, None], imp.kick, 0.0))
    dus = jnp.zeros(block).at[at].add(jnp.where(inside, imp.dU, 0.0))
    return kicks, dus
