"""The exponential Adams–Bashforth-2 integrator with a trapezoidal corrector (PEC).

The linear part of the `ClosedLoop` is integrated exactly (``e^{Lh}`` and the φ-functions
from one matrix exponential per rollout, `init`), the remainder ``N`` by an exponential AB2
predictor with a trapezoidal corrector evaluated at the predicted state: **one** evaluation of
the dynamics per step (`step`). The 639 rad/s structural mode keeps its amplitude and phase at
any step; the step is set by the small remainder and by the peak search. How it converges is in
``docs/method.md``. Matrix–vector products are sums of columns (`matvec`), so XLA fuses each
step into a few loops over the batch.

**Failure as a value.** A predicted state that is non-finite or beyond ``bound`` freezes the
state where it was and sets `StepState.diverged`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ._closed_loop import ClosedLoop
from ..numerics._linalg import matvec
from ..numerics._loop_algebra import held_exponential


class ExponentialAB2(NamedTuple):
    """The integrator's constants for one step ``h`` (s): ``Et = e^{Lh}ᵀ``; ``P12t``, ``P2t``
    the φ-blocks acting on the remainder (transposed for `matvec`); ``g_full``, ``g_nu`` the
    responses to a unit ``u_s`` and a unit noise over a step; ``bound`` the divergence limit."""

    Et: jnp.ndarray
    P12t: jnp.ndarray
    P2t: jnp.ndarray
    g_full: jnp.ndarray
    g_nu: jnp.ndarray
    h: float
    bound: jnp.ndarray


class StepState(NamedTuple):
    """The loop at ``t_k = k h``: ``z`` (nz,) the plant's and observer's state, ``ddq`` and
    ``dddq`` (n,) its accelerations and jerks, ``u`` (N) the input and ``fb_rate`` (N/s) the
    feedback's rate, ``us`` (N) the held shaped input, ``rem`` and ``rem_prev`` the remainder at
    ``t_k`` and ``t_{k−1}``, ``diverged`` whether the state is frozen, ``k`` the step count."""

    z: jnp.ndarray
    ddq: jnp.ndarray
    dddq: jnp.ndarray
    u: jnp.ndarray
    fb_rate: jnp.ndarray
    us: jnp.ndarray
    rem: jnp.ndarray
    rem_prev: jnp.ndarray
    diverged: jnp.ndarray
    k: jnp.ndarray


class StepInputs(NamedTuple):
    """What a step takes from outside: the noise at both ends, the impulses' kick and the jump
    of ``u_s`` inside the step (`jflex.simulation._impulses.block_inputs`)."""

    nu: jnp.ndarray
    nu_next: jnp.ndarray
    kick: jnp.ndarray
    dus: jnp.ndarray


class Dense(NamedTuple):
    """A step's dense information for the metrics: the states at both ends and the noise at
    its start (what the Hermite peak search and the accumulators read)."""

    y0: StepState
    y1: StepState
    nu: jnp.ndarray


def init(loop: ClosedLoop, h: float, bound) -> ExponentialAB2:
    """The exponentials of ``loop``'s linear part for steps of ``h`` (s)."""
    n, nz = loop.n, loop.L.shape[0]
    rem_dirs = [jnp.eye(nz)[:, n:2 * n], loop.h_ext[:, None]]     # where the remainder's entries act
    if loop.xi_dir is not None:
        rem_dirs.append(loop.xi_dir[:, None])
    V = jnp.concatenate(rem_dirs + [loop.b[:, None], loop.b_nu[:, None]], axis=1)
    E, Phi1, Phi2 = held_exponential(loop.L, V, h, order=2)
    r = V.shape[1] - 2
    return ExponentialAB2(E.T, (Phi1[:, :r] + Phi2[:, :r]).T, Phi2[:, :r].T, Phi1[:, r], Phi1[:, r + 1], h, bound)


def initial_state(s: ExponentialAB2, loop: ClosedLoop, z0, nu0, zero) -> StepState:
    """The state at t = 0 from ``z0``; ``zero`` (a zero that depends on every input) starts
    the held input and the flag as batched as the rest (the counter stays unbatched)."""
    ev = loop.evaluate(z0, 0.0, zero, nu0)
    dddq = loop.jerk(z0[:2 * loop.n], ev, ev.rem, s.h)
    return StepState(z0, ev.ddq, dddq, ev.u, ev.fb_rate, zero, ev.rem, ev.rem, zero != 0, jnp.asarray(0))


def step(s: ExponentialAB2, loop: ClosedLoop, y: StepState, inp: StepInputs) -> tuple[StepState, Dense]:
    """One step: ``(the state at t_{k+1}, the step's Dense information)``."""
    nx, h = 2 * loop.n, s.h
    us_next = y.us + inp.dus
    # exponential Adams–Bashforth 2: the linear part and u_s exactly, the remainder linear in t
    z_new = (matvec(s.Et, y.z) + s.g_full * y.us + s.g_nu * inp.nu + inp.kick
             + matvec(s.P12t, y.rem) - matvec(s.P2t, y.rem_prev))
    bad = ~jnp.all(jnp.isfinite(z_new)) | jnp.any(jnp.abs(z_new[:nx]) > s.bound)
    diverged = y.diverged | bad
    z_new = jnp.where(diverged, y.z, z_new)
    k = y.k + 1
    ev = loop.evaluate(z_new, k * h, us_next, inp.nu_next)
    dddq = loop.jerk(z_new[:nx], ev, y.rem, h)
    # trapezoidal corrector with the remainder at the predicted state (PEC: no second
    # evaluation): the remainder's ramp over the step becomes (rem_n − rem)/h
    z_new = jnp.where(diverged, y.z, z_new + matvec(s.P2t, ev.rem - 2.0 * y.rem + y.rem_prev))
    y1 = StepState(z_new, ev.ddq, dddq, ev.u, ev.fb_rate, us_next, ev.rem, y.rem, diverged, k)
    return y1, Dense(y, y1, inp.nu)
