"""The plant driven by a recorded force: what an identification experiment simulates.

The force is a sequence of samples ``u_k``, each held over ``[k T, (k + 1) T)`` (a zero-order hold,
as a rig's amplifier holds its command), or the output of a digital cart-position PD loop that
keeps the cart on its track, ``u_k = u_exc,k − K_P y_k − K_D (y_k − y_{k−1}) / T`` on the measured
position ``y``. Each sample interval is cut into ``substeps`` steps of a two-stage exponential
integrator (ETD2RK, Cox & Matthews 2002): the plant's linearisation at rest, damping included,
is integrated exactly (``e^{Ah}`` and the φ-functions from one matrix exponential), the
remainder ``r = q̈(x, u) − A_acc x − B_acc u`` (the geometry's nonlinearity and the Coulomb
friction) by an exponential Euler predictor and a trapezoidal corrector. Every step lies inside
one hold, so the jumps of the force are exact. The 639 rad/s mode keeps its amplitude and its
damping at any step; at 1 ms the states equal a DOP853 integration to about 10⁻⁶ relative
(``tests/test_identify.py``).

Pure JAX: ``jit``, ``vmap`` and forward-mode derivatives (``jvp``, ``jacfwd``: what the
identification's Jacobian uses) in every parameter of the `Plant`, the initial state and the force.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from ._linalg import expm_balanced_forward
from ._linear import linearize
from ._closed_loop import SCALAR_DYNAMICS_MAX_LINKS
from ._plant import Plant, dynamics_constants, forward_dynamics, forward_dynamics_scalar


class ForcedStep(NamedTuple):
    """The integrator's constants for steps of ``h``: ``E = e^{Ah}``, ``P1 = Φ₁`` and ``P2 = Φ₂``
    on the acceleration rows (the responses to a constant and to a ramp), ``B_acc``, ``A_acc``."""

    E: jnp.ndarray
    P1: jnp.ndarray
    P2: jnp.ndarray
    A_acc: jnp.ndarray
    B_acc: jnp.ndarray


class PD(NamedTuple):
    """A digital cart-position loop on the measured position: gains ``kp`` (N/m), ``kd`` (N·s/m)."""

    kp: jnp.ndarray
    kd: jnp.ndarray


def forced_step(plant: Plant, h: float) -> ForcedStep:
    """The exponentials of the plant's linear part for steps of ``h`` (s)."""
    lin = linearize(plant)
    A = lin.A
    nx, n = A.shape[0], plant.n_dof
    V = jnp.concatenate([jnp.zeros((n, n)), jnp.eye(n)])          # the remainder enters the accelerations
    aug = jnp.block([[A * h, V * h, jnp.zeros((nx, n))],
                     [jnp.zeros((n, nx + n)), jnp.eye(n)],
                     [jnp.zeros((n, nx + 2 * n))]])
    X = expm_balanced_forward(aug)
    return ForcedStep(X[:nx, :nx], X[:nx, nx:nx + n], X[:nx, nx + n:], A[n:], lin.B[n:, 0])


def _accelerations(plant: Plant):
    """``q̈(x, u)``: the scalar form for short poles (as the closed loop), else the matrix form."""
    n = plant.n_dof
    if plant.n_links <= SCALAR_DYNAMICS_MAX_LINKS:
        consts = dynamics_constants(plant)
        return lambda x, u: forward_dynamics_scalar(consts, x[:n], x[n:], u)
    return lambda x, u: forward_dynamics(plant, x[:n], x[n:], u)


def _hold(acc, s: ForcedStep, x, u, substeps: int):
    """The state after one sample interval with the force ``u`` held (``acc`` the dynamics)."""
    b = s.P1 @ s.B_acc

    def rem(x):
        return acc(x, u) - s.A_acc @ x - s.B_acc * u

    def one(x, _):
        r0 = rem(x)
        a = s.E @ x + b * u + s.P1 @ r0
        return a + s.P2 @ (rem(a) - r0), None

    return lax.scan(one, x, None, length=substeps)[0] if substeps > 1 else one(x, None)[0]


def forced_rollout(plant: Plant, u, sample_period: float, *, x0=None, substeps: int = 1):
    """The plant from ``x0`` (default rest) under the force samples ``u`` (K,), each held for
    ``sample_period`` (s, static) and integrated in ``substeps`` steps (static).

    **Returns** the states ``(q, q̇)`` at ``t_k = k T``, ``k = 0 … K``: shape (K + 1, 2 n).
    """
    nx = 2 * plant.n_dof
    x0 = jnp.zeros(nx) if x0 is None else jnp.asarray(x0, dtype=float)
    s = forced_step(plant, float(sample_period) / substeps)
    acc = _accelerations(plant)

    def sample(x, uk):
        x1 = _hold(acc, s, x, uk, substeps)
        return x1, x1

    _, xs = lax.scan(sample, x0, jnp.asarray(u, dtype=float))
    return jnp.concatenate([x0[None], xs])


def pd_rollout(plant: Plant, u_exc, sample_period: float, pd: PD, noise, quantum, *, substeps: int = 1):
    """The plant from rest inside the PD loop: at each sample the position is measured (``noise``
    (K,) m added, then rounded to ``quantum`` m when > 0), the force computed and held.

    **Returns** ``(states (K + 1, 2n), u (K,) the applied force, y (K,) the measured positions)``.
    """
    nx = 2 * plant.n_dof
    s = forced_step(plant, float(sample_period) / substeps)
    T = float(sample_period)
    acc = _accelerations(plant)

    def sample(carry, inp):
        x, y_prev = carry
        uk_exc, nu = inp
        y = x[0] + nu
        y = jnp.where(quantum > 0, jnp.round(y / jnp.where(quantum > 0, quantum, 1.0)) * quantum, y)
        uk = uk_exc - pd.kp * y - pd.kd * (y - y_prev) / T
        x1 = _hold(acc, s, x, uk, substeps)
        return (x1, y), (x1, uk, y)

    x0 = jnp.zeros(nx)
    _, (xs, us, ys) = lax.scan(sample, (x0, jnp.asarray(0.0)), (jnp.asarray(u_exc, dtype=float), noise))
    return jnp.concatenate([x0[None], xs]), us, ys


forced_rollout_jit = jax.jit(forced_rollout, static_argnames=("sample_period", "substeps"))
pd_rollout_jit = jax.jit(pd_rollout, static_argnames=("sample_period", "substeps"))
