"""The plant driven by a recorded force: what an identification experiment simulates.

The force is a sequence of samples ``u_k``, each held over ``[k T, (k + 1) T)`` (a zero-order hold,
as a rig's amplifier holds its command), or the output of a digital cart-position PD loop that
keeps the cart on its track, ``u_k = u_exc,k − K_P y_k − K_D (y_k − y_{k−1}) / T`` on the measured
position ``y``. Each sample interval is cut into ``substeps`` steps of the fourth-order
exponential Runge–Kutta scheme ETDRK4 (Cox & Matthews 2002): the plant's linearisation at rest,
damping included, is integrated exactly (``e^{Ah}``, ``e^{Ah/2}`` and the φ-functions from two
matrix exponentials), the rest of the accelerations (the held force, the geometry's
nonlinearity and the Coulomb friction) by four evaluations a step. Every step lies inside one
hold, so the jumps of the force are exact. The 639 rad/s mode keeps its amplitude and its
damping at any step. Against a DOP853 integration of the independently derived plant
(``tests/test_forced.py``) at one step a millisecond: 10⁻⁸ relative, and with the Coulomb
friction's tanh, which turns within a few steps where the cart reverses, 10⁻⁶.

Pure JAX: ``jit``, ``vmap`` and forward-mode derivatives (``jvp``, ``jacfwd``: what the
identification's Jacobian uses) in every parameter of the `Plant`, the initial state and the force.
"""

from __future__ import annotations

import math

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from ..numerics._linalg import expm_balanced_forward
from ..plant._linear import linearize
from ..numerics._loop_algebra import held_exponential
from ..simulation._closed_loop import SCALAR_DYNAMICS_MAX_LINKS
from ..plant._plant import Plant, dynamics_constants, forward_dynamics, forward_dynamics_scalar


class ForcedStep(NamedTuple):
    """The integrator's constants for steps of ``h``: ``E = e^{Ah}``, ``E2 = e^{Ah/2}``, ``Q1 =
    (h/2) φ₁(Ah/2) V`` and the weights ``F1``, ``F2``, ``F3`` of ETDRK4 (``V`` the acceleration
    rows, where the remainder enters), and ``A_acc`` the acceleration rows of ``A``."""

    E: jnp.ndarray
    E2: jnp.ndarray
    Q1: jnp.ndarray
    F1: jnp.ndarray
    F2: jnp.ndarray
    F3: jnp.ndarray
    A_acc: jnp.ndarray


class PD(NamedTuple):
    """A digital cart-position loop on the measured position: gains ``kp`` (N/m), ``kd`` (N·s/m)."""

    kp: jnp.ndarray
    kd: jnp.ndarray


def forced_step(plant: Plant, h: float) -> ForcedStep:
    """The exponentials of the plant's linear part for steps of ``h`` (s)."""
    lin = linearize(plant)
    A, n = lin.A, plant.n_dof
    V = jnp.concatenate([jnp.zeros((n, n)), jnp.eye(n)])
    E, p1, p2, p3 = held_exponential(A, V, h, order=3, expm=expm_balanced_forward)
    E2, q1, _, _ = held_exponential(A, V, h / 2, order=3, expm=expm_balanced_forward)
    return ForcedStep(E, E2, q1, p1 - 3 * p2 + 4 * p3, p2 - 2 * p3, 4 * p3 - p2, A[n:])


def _accelerations(plant: Plant):
    """``q̈(x, u)``: the scalar form for short poles (as the closed loop), else the matrix form."""
    n = plant.n_dof
    if plant.n_links <= SCALAR_DYNAMICS_MAX_LINKS:
        consts = dynamics_constants(plant)
        return lambda x, u: forward_dynamics_scalar(consts, x[:n], x[n:], u)
    return lambda x, u: forward_dynamics(plant, x[:n], x[n:], u)


def _hold(acc, s: ForcedStep, x, u, substeps: int):
    """The state after one sample interval with the force ``u`` held (``acc`` the dynamics): ETDRK4
    (Cox & Matthews 2002) on ``ẋ = A x + V N(x)``, ``N = q̈(x, u) − A_acc x`` the accelerations
    beyond the homogeneous linear part (the held force among them)."""

    def N(x):
        return acc(x, u) - s.A_acc @ x

    def one(x, _):
        nx = N(x)
        a = s.E2 @ x + s.Q1 @ nx
        na = N(a)
        b = s.E2 @ x + s.Q1 @ na
        nb = N(b)
        c = s.E2 @ a + s.Q1 @ (2.0 * nb - nx)
        return s.E @ x + s.F1 @ nx + 2.0 * s.F2 @ (na + nb) + s.F3 @ N(c), None

    return lax.scan(one, x, None, length=substeps)[0] if substeps > 1 else one(x, None)[0]


def hold_substeps(sample_period: float, dt: float) -> int:
    """The steps a sample interval of ``sample_period`` (s) is integrated in: the fewest of at
    most ``dt`` (s) each."""
    return max(1, math.ceil(float(sample_period) / float(dt) - 1e-9))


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
