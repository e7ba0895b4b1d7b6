"""The N-link lumped flexible pole on a cart: parameters, energies and Euler–Lagrange dynamics.

Coordinates ``q = (x, θ1, …, θN)``: the cart position, the angle of link 1 from the **upward**
vertical, and the angle of each further link **relative** to the one below it (the paper's
convention for N = 2). Each link is a massless rod of length ``l_i`` carrying a point mass
``m_i`` at its midpoint; a torsional spring ``k_1`` joins the cart and link 1, ``k_i`` joins
links i-1 and i. The only input is the horizontal force on the cart, ``τ = (f, 0, …, 0)``.

The closed form is written in absolute angles ``φ = cumsum(θ)``, where the kinetic energy of the
point masses is ``T = ½ M_tot ẋ² + ẋ Σ c_j cos φ_j φ̇_j + ½ Σ D_jk cos(φ_j − φ_k) φ̇_j φ̇_k`` with
``a_ij`` the lever of mass ``i`` on angle ``j`` (``l_j`` below it, ``l_i/2`` on its own link),
``c = aᵀ m`` and ``D = aᵀ diag(m) a``; the relative coordinates follow by the constant map
``T_q = blockdiag(1, lower-triangular ones)``. Tests check it against automatic differentiation
of ``T − V`` written from the point-mass positions, and against eq. (2) for N = 2.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ._linalg import spd_solve
from ._trig import sincos


class Plant(NamedTuple):
    """Physical parameters (SI units) of the cart and its N-link pole, a pytree of arrays.

    **Fields:**
    - `cart_mass`: cart mass M, kg (scalar).
    - `link_masses`: point mass of each link at its midpoint, kg, shape (N,).
    - `link_lengths`: length of each link, m, shape (N,).
    - `joint_stiffness`: torsional stiffness of each joint (cart–link 1 first), N·m/rad, (N,).
    - `gravity`: gravitational acceleration, m/s² (scalar; the paper used 9.8).
    """

    cart_mass: jnp.ndarray
    link_masses: jnp.ndarray
    link_lengths: jnp.ndarray
    joint_stiffness: jnp.ndarray
    gravity: jnp.ndarray

    @property
    def n_links(self) -> int:
        return int(np.shape(self.link_masses)[-1])

    @property
    def n_dof(self) -> int:
        return self.n_links + 1


def make_plant(cart_mass, link_masses, link_lengths, joint_stiffness, gravity=9.8) -> Plant:
    """Build a validated `Plant` (float64 arrays); raises `ValueError` naming a bad value."""
    m = np.atleast_1d(np.asarray(link_masses, dtype=float))
    l = np.atleast_1d(np.asarray(link_lengths, dtype=float))
    k = np.atleast_1d(np.asarray(joint_stiffness, dtype=float))
    if not (m.ndim == l.ndim == k.ndim == 1 and m.shape == l.shape == k.shape and m.size >= 1):
        raise ValueError(
            f"link_masses, link_lengths and joint_stiffness must be lists of the same length ≥ 1, "
            f"got lengths {m.size}, {l.size}, {k.size}")
    checks = [("cart_mass", np.atleast_1d(float(cart_mass)), "positive", lambda v: v > 0),
              ("link_masses", m, "positive", lambda v: v > 0),
              ("link_lengths", l, "positive", lambda v: v > 0),
              ("joint_stiffness", k, "non-negative", lambda v: v >= 0),
              ("gravity", np.atleast_1d(float(gravity)), "non-negative", lambda v: v >= 0)]
    for name, v, what, ok in checks:
        if not np.all(np.isfinite(v)) or not np.all(ok(v)):
            shown = v.tolist() if v.size > 1 else float(v[0])
            raise ValueError(f"plant.{name} = {shown} is invalid: every value must be finite and {what}")
    return Plant(jnp.asarray(float(cart_mass)), jnp.asarray(m), jnp.asarray(l), jnp.asarray(k),
                 jnp.asarray(float(gravity)))


def _levers(plant: Plant):
    """``c = aᵀm`` and ``D = aᵀ diag(m) a`` (see the module docstring)."""
    m, l = plant.link_masses, plant.link_lengths
    n = m.shape[-1]
    below = jnp.tril(jnp.ones((n, n)), -1)  # j < i
    a = below * l[None, :] + jnp.eye(n) * (l / 2)[None, :]
    c = a.T @ m
    D = a.T @ (m[:, None] * a)
    return c, D


def _to_absolute(n: int):
    """The constant map from relative joint angles θ to absolute angles φ = cumsum(θ)."""
    return jnp.tril(jnp.ones((n, n)))


def mass_matrix(plant: Plant, q) -> jnp.ndarray:
    """Inertia matrix ``M(q)``, shape (N+1, N+1) — eq. (2) for N = 2."""
    c, D = _levers(plant)
    n = c.shape[0]
    Lt = _to_absolute(n)
    phi = Lt @ q[1:]
    cp, sp = jnp.cos(phi), jnp.sin(phi)
    Dphi = D * (cp[:, None] * cp[None, :] + sp[:, None] * sp[None, :])
    m_tot = plant.cart_mass + jnp.sum(plant.link_masses)
    top = (c * cp) @ Lt                      # row x, mapped to relative angles
    block = Lt.T @ Dphi @ Lt
    return jnp.block([[m_tot[None, None], top[None, :]], [top[:, None], block]])


def coriolis(plant: Plant, q, dq) -> jnp.ndarray:
    """Coriolis and centripetal forces ``n(q, q̇)`` (eq. (3), derived from the Lagrangian)."""
    c, D = _levers(plant)
    Lt = _to_absolute(c.shape[0])
    phi, dphi = Lt @ q[1:], Lt @ dq[1:]
    cp, sp = jnp.cos(phi), jnp.sin(phi)
    w2 = dphi**2
    h_x = -jnp.sum(c * sp * w2)
    sin_diff = sp[:, None] * cp[None, :] - cp[:, None] * sp[None, :]  # sin(φ_j − φ_k)
    h_phi = (D * sin_diff) @ w2
    return jnp.concatenate([h_x[None], Lt.T @ h_phi])


def gravity_forces(plant: Plant, q) -> jnp.ndarray:
    """Gravity vector ``g(q) = ∂V_g/∂q`` (eq. (4))."""
    c, _ = _levers(plant)
    Lt = _to_absolute(c.shape[0])
    phi = Lt @ q[1:]
    g_phi = -plant.gravity * c * jnp.sin(phi)
    return jnp.concatenate([jnp.zeros(1), Lt.T @ g_phi])


def gravity_jacobian_at_rest(plant: Plant) -> jnp.ndarray:
    """``∂g/∂q`` at upright rest in closed form, ``−g Tᵀ diag(c) T`` on the angles (the
    derivative of `gravity_forces` at q = 0; the gravity term of eq. (13))."""
    c, _ = _levers(plant)
    Lt = _to_absolute(c.shape[0])
    return jnp.pad(-plant.gravity * (Lt.T * c[None, :]) @ Lt, ((1, 0), (1, 0)))


def stiffness_matrix(plant: Plant) -> jnp.ndarray:
    """Joint stiffness matrix ``K`` (eq. (5)): zero for the cart, ``diag(k)`` for the joints."""
    return jnp.diag(jnp.concatenate([jnp.zeros(1), plant.joint_stiffness]))


def bias_forces(plant: Plant, q, dq) -> jnp.ndarray:
    """``n(q, q̇) + g(q) + K q``: everything but the inertial term of eq. (1)."""
    k_q = jnp.concatenate([jnp.zeros(1), plant.joint_stiffness * q[1:]])
    return coriolis(plant, q, dq) + gravity_forces(plant, q) + k_q


def inverse_dynamics(plant: Plant, q, dq, ddq) -> jnp.ndarray:
    """Generalised forces ``τ = M q̈ + n + g + K q`` that produce ``q̈`` (eq. (7))."""
    return mass_matrix(plant, q) @ ddq + bias_forces(plant, q, dq)


def forward_dynamics(plant: Plant, q, dq, force) -> jnp.ndarray:
    """Accelerations ``q̈`` under a horizontal cart force ``force`` (N)."""
    tau = jnp.zeros(q.shape[0]).at[0].set(force)
    return spd_solve(mass_matrix(plant, q), tau - bias_forces(plant, q, dq))


def kinetic_energy(plant: Plant, q, dq) -> jnp.ndarray:
    return 0.5 * dq @ mass_matrix(plant, q) @ dq


def potential_energy(plant: Plant, q) -> jnp.ndarray:
    """Gravity on the point masses plus the spring energy ``½ Σ k_i θ_i²``."""
    c, _ = _levers(plant)
    phi = _to_absolute(c.shape[0]) @ q[1:]
    return plant.gravity * jnp.sum(c * jnp.cos(phi)) + 0.5 * jnp.sum(plant.joint_stiffness * q[1:] ** 2)


def energy(plant: Plant, q, dq) -> jnp.ndarray:
    """Total mechanical energy ``T + V`` (J); conserved by unforced motion."""
    return kinetic_energy(plant, q, dq) + potential_energy(plant, q)


def dynamics_constants(plant: Plant):
    """The position-independent parts of the dynamics, hoisted out of a time loop:
    ``(m_tot, c, D, k, g)`` (see the module docstring)."""
    c, D = _levers(plant)
    return plant.cart_mass + jnp.sum(plant.link_masses), c, D, plant.joint_stiffness, plant.gravity


def forward_dynamics_scalar(consts, q, dq, force):
    """`forward_dynamics` written as scalar expressions, for the inside of vmapped scans.

    Same equations, solved in absolute angles: with ``a = (ẍ, φ̈)``,
    ``M_φ(φ) a = T⁻ᵀ(τ − K q) − h_φ − g_φ``, then ``θ̈_i = φ̈_i − φ̈_{i−1}``. ``M_φ`` is
    factorised by an unrolled LDLᵀ on scalars (no square roots, one division per pivot) and the
    angles' sines and cosines come from one `sincos` each: no small-matrix kernels and no
    library calls, so XLA fuses the whole evaluation into one loop over the batch (measured
    ~10× faster on CPU than the matrix form under ``vmap``). Tests check it against
    `forward_dynamics`.
    """
    m_tot, c, D, k, g = consts
    N = c.shape[0]
    th = [q[i + 1] for i in range(N)]
    dth = [dq[i + 1] for i in range(N)]
    phi, dphi = [], []
    acc, dacc = 0.0, 0.0
    for i in range(N):
        acc, dacc = acc + th[i], dacc + dth[i]
        phi.append(acc)
        dphi.append(dacc)
    sp, cp = zip(*(sincos(p) for p in phi))
    w2 = [d * d for d in dphi]
    # M_φ entries, index 0 = cart, 1..N = absolute angles
    Mp = [[None] * (N + 1) for _ in range(N + 1)]
    Mp[0][0] = m_tot
    for j in range(N):
        Mp[0][j + 1] = Mp[j + 1][0] = c[j] * cp[j]
        for l in range(j, N):
            Mp[j + 1][l + 1] = Mp[l + 1][j + 1] = D[j, l] * (cp[j] * cp[l] + sp[j] * sp[l])
    # right-hand side: T⁻ᵀ(τ − K q) − h_φ − g_φ
    tq = [-k[i] * th[i] for i in range(N)]                     # spring torques on θ
    gen = [force] + [tq[j] - (tq[j + 1] if j + 1 < N else 0.0) for j in range(N)]   # T⁻ᵀ
    rhs = [gen[0] + sum(c[j] * sp[j] * w2[j] for j in range(N))]
    for j in range(N):
        h = sum(D[j, l] * (sp[j] * cp[l] - cp[j] * sp[l]) * w2[l] for l in range(N))
        rhs.append(gen[j + 1] - h + g * c[j] * sp[j])
    # M_φ = L D Lᵀ on scalars (unit lower L), then the two triangular solves
    n = N + 1
    Lc = [[None] * n for _ in range(n)]
    Dg, inv = [None] * n, [None] * n
    for i in range(n):
        for j in range(i):
            Lc[i][j] = (Mp[i][j] - sum(Lc[i][p] * Lc[j][p] * Dg[p] for p in range(j))) * inv[j]
        Dg[i] = Mp[i][i] - sum(Lc[i][p] * Lc[i][p] * Dg[p] for p in range(i))
        inv[i] = 1.0 / Dg[i]
    y = []
    for i in range(n):
        y.append(rhs[i] - sum(Lc[i][p] * y[p] for p in range(i)))
    a = [None] * n
    for i in reversed(range(n)):
        a[i] = y[i] * inv[i] - sum(Lc[p][i] * a[p] for p in range(i + 1, n))
    ddth = [a[1]] + [a[i + 1] - a[i] for i in range(1, N)]
    # Σ aᵢ eᵢ rather than a stack: under vmap a stack of batched scalars comes out batch-minor,
    # and XLA then recomputes the whole evaluation for a transposed copy (measured in a rollout)
    return sum(v * e for v, e in zip([a[0]] + ddth, jnp.eye(n)))
