"""The N-link lumped flexible pole on a cart: parameters, energies and Euler–Lagrange dynamics.

Coordinates ``q = (x, θ1, …, θN)``: the cart position, the angle of link 1 from the **upward**
vertical, and the angle of each further link **relative** to the one below it (the paper's
convention for N = 2). Each link is a massless rod of length ``l_i`` carrying a point mass
``m_i`` at its midpoint; a torsional spring ``k_1`` joins the cart and link 1, ``k_i`` joins
links i-1 and i. The only input is the horizontal force on the cart, ``τ = (f, 0, …, 0)``.

**Damping and friction.** The non-conservative generalised forces are exactly
``[f − c_v ẋ − F(ẋ) tanh(ẋ / v_s), −c_1 θ̇_1, …, −c_N θ̇_N]``: viscous cart friction ``c_v``, a
smoothed Coulomb friction of level ``F(ẋ) = F_c + (F_s − F_c) exp(−(ẋ / v_st)²)`` (``v_s`` the
velocity over which it turns; the Stribeck term raises the level to the breakaway force ``F_s``
near rest, ``v_st`` the Stribeck velocity; ``F_s = 0`` is none, ``F = F_c``), and a viscous damper
on each joint, acting on the same relative angle as its spring. A term that is zero is stored as
None (`make_plant` does so): it is then absent from every program, and results are bit-identical
to the undamped model's (zeros added inside a fused loop change how XLA contracts its products,
and with them the last bits). `with_terms` gives a plant whose terms are all arrays, for callers
that vary or fit them. The linear model (`jflex.linearize`) keeps the
viscous terms only: Coulomb friction and stiction have no linearisation at rest and stays in the nonlinear plant.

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

from ..numerics._linalg import spd_solve
from ..numerics._trig import sincos


class Plant(NamedTuple):
    """Physical parameters (SI units) of the cart and its N-link pole, a pytree of arrays.

    **Fields:**
    - `cart_mass`: cart mass M, kg (scalar).
    - `link_masses`: point mass of each link at its midpoint, kg, shape (N,).
    - `link_lengths`: length of each link, m, shape (N,).
    - `joint_stiffness`: torsional stiffness of each joint (cart–link 1 first), N·m/rad, (N,).
    - `gravity`: gravitational acceleration, m/s² (scalar; the paper used 9.8).
    - `joint_damping`: viscous damping of each joint, N·m·s/rad, (N,); None = none.
    - `cart_friction`: viscous friction of the cart, N·s/m (scalar); None = none.
    - `cart_coulomb`: Coulomb friction force of the cart, N (scalar); None = none.
    - `coulomb_velocity`: velocity scale ``v_s`` of the smoothed Coulomb law, m/s (scalar, > 0).
    - `cart_stiction`: the breakaway force ``F_s`` of the Stribeck term, N (scalar, ≥ `cart_coulomb`);
      None = none.
    - `stribeck_velocity`: the Stribeck velocity ``v_st``, m/s (scalar, > 0).
    """

    cart_mass: jnp.ndarray
    link_masses: jnp.ndarray
    link_lengths: jnp.ndarray
    joint_stiffness: jnp.ndarray
    gravity: jnp.ndarray
    joint_damping: jnp.ndarray | None = None
    cart_friction: jnp.ndarray | None = None
    cart_coulomb: jnp.ndarray | None = None
    coulomb_velocity: jnp.ndarray = 0.01
    cart_stiction: jnp.ndarray | None = None
    stribeck_velocity: jnp.ndarray = 0.02

    @property
    def n_links(self) -> int:
        return int(np.shape(self.link_masses)[-1])

    @property
    def n_dof(self) -> int:
        return self.n_links + 1


def make_plant(cart_mass, link_masses, link_lengths, joint_stiffness, gravity=9.8, joint_damping=None,
               cart_friction=0.0, cart_coulomb=0.0, coulomb_velocity=0.01, cart_stiction=0.0,
               stribeck_velocity=0.02) -> Plant:
    """Build a validated `Plant` (float64 arrays); raises `ValueError` naming a bad value.
    ``joint_damping`` None is no damping; the friction terms default to none. A term that is zero
    is stored as None (see the module docstring)."""
    m = np.atleast_1d(np.asarray(link_masses, dtype=float))
    l = np.atleast_1d(np.asarray(link_lengths, dtype=float))
    k = np.atleast_1d(np.asarray(joint_stiffness, dtype=float))
    c = np.zeros_like(k) if joint_damping is None else np.atleast_1d(np.asarray(joint_damping, dtype=float))
    if not (m.ndim == l.ndim == k.ndim == c.ndim == 1 and m.shape == l.shape == k.shape and m.size >= 1):
        raise ValueError(
            f"link_masses, link_lengths and joint_stiffness must be lists of the same length ≥ 1, "
            f"got lengths {m.size}, {l.size}, {k.size}")
    if c.shape != k.shape:
        raise ValueError(f"plant.joint_damping has {c.size} values, expected {k.size} (one per joint)")
    scalars = {name: np.atleast_1d(float(v)) for name, v in (
        ("cart_mass", cart_mass), ("gravity", gravity), ("cart_friction", cart_friction),
        ("cart_coulomb", cart_coulomb), ("coulomb_velocity", coulomb_velocity), ("cart_stiction", cart_stiction),
        ("stribeck_velocity", stribeck_velocity))}
    checks = [("cart_mass", scalars["cart_mass"], "positive", lambda v: v > 0),
              ("link_masses", m, "positive", lambda v: v > 0),
              ("link_lengths", l, "positive", lambda v: v > 0),
              ("joint_stiffness", k, "non-negative", lambda v: v >= 0),
              ("gravity", scalars["gravity"], "non-negative", lambda v: v >= 0),
              ("joint_damping", c, "non-negative", lambda v: v >= 0),
              ("cart_friction", scalars["cart_friction"], "non-negative", lambda v: v >= 0),
              ("cart_coulomb", scalars["cart_coulomb"], "non-negative", lambda v: v >= 0),
              ("coulomb_velocity", scalars["coulomb_velocity"], "positive", lambda v: v > 0),
              ("cart_stiction", scalars["cart_stiction"], "non-negative", lambda v: v >= 0),
              ("stribeck_velocity", scalars["stribeck_velocity"], "positive", lambda v: v > 0)]
    for name, v, what, ok in checks:
        if not np.all(np.isfinite(v)) or not np.all(ok(v)):
            shown = v.tolist() if v.size > 1 else float(v[0])
            raise ValueError(f"plant.{name} = {shown} is invalid: every value must be finite and {what}")
    stiction, coulomb = float(scalars["cart_stiction"][0]), float(scalars["cart_coulomb"][0])
    if 0 < stiction < coulomb:
        raise ValueError(f"plant.cart_stiction = {stiction:g} is below plant.cart_coulomb = {coulomb:g}: the "
                         f"breakaway force is at least the Coulomb force (or 0 for no Stribeck term)")
    s = {name: jnp.asarray(float(v[0])) for name, v in scalars.items()}
    nonzero = lambda name: s[name] if float(s[name]) != 0 else None
    return Plant(s["cart_mass"], jnp.asarray(m), jnp.asarray(l), jnp.asarray(k), s["gravity"],
                 jnp.asarray(c) if np.any(c != 0) else None, nonzero("cart_friction"), nonzero("cart_coulomb"),
                 s["coulomb_velocity"], nonzero("cart_stiction"), s["stribeck_velocity"])


OPTIONAL_TERMS = ("joint_damping", "cart_friction", "cart_coulomb", "cart_stiction")


def with_terms(plant: Plant) -> Plant:
    """``plant`` with every optional term an array (zeros where it was None)."""
    zero = jnp.zeros_like(plant.cart_mass)
    return plant._replace(
        joint_damping=jnp.zeros_like(plant.joint_stiffness) if plant.joint_damping is None else plant.joint_damping,
        cart_friction=zero if plant.cart_friction is None else plant.cart_friction,
        cart_coulomb=zero if plant.cart_coulomb is None else plant.cart_coulomb,
        coulomb_velocity=jnp.asarray(plant.coulomb_velocity, dtype=float),
        cart_stiction=zero if plant.cart_stiction is None else plant.cart_stiction,
        stribeck_velocity=jnp.asarray(plant.stribeck_velocity, dtype=float))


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


def damping_matrix(plant: Plant) -> jnp.ndarray:
    """The viscous terms ``diag(c_v, c_1, …, c_N)``: ``N_L`` of eq. (12) with damping."""
    n = plant.n_dof
    if plant.joint_damping is None and plant.cart_friction is None:
        return jnp.zeros((n, n))
    p = with_terms(plant)
    return jnp.diag(jnp.concatenate([p.cart_friction[None], p.joint_damping]))


def cart_friction_force(plant: Plant, dx):
    """``c_v ẋ + F(ẋ) tanh(ẋ / v_s)`` (N, opposing the motion), ``F`` the Coulomb level with
    its Stribeck term (the module docstring), or None without friction. A stiction of 0 (an
    array, from `with_terms`) adds nothing: the breakaway force is then the Coulomb force."""
    terms = []
    if plant.cart_friction is not None:
        terms.append(plant.cart_friction * dx)
    level = plant.cart_coulomb
    if plant.cart_stiction is not None:
        coulomb = 0.0 if level is None else level
        excess = jnp.where(plant.cart_stiction > 0, plant.cart_stiction - coulomb, 0.0)
        level = coulomb + excess * jnp.exp(-jnp.square(dx / plant.stribeck_velocity))
    if level is not None:
        terms.append(level * jnp.tanh(dx / plant.coulomb_velocity))
    return sum(terms[1:], terms[0]) if terms else None


def bias_forces(plant: Plant, q, dq) -> jnp.ndarray:
    """``n(q, q̇) + g(q) + K q`` and the friction: everything but the inertial term of eq. (1)."""
    k_q = jnp.concatenate([jnp.zeros(1), plant.joint_stiffness * q[1:]])
    out = coriolis(plant, q, dq) + gravity_forces(plant, q) + k_q
    friction = cart_friction_force(plant, dq[0])
    if friction is not None:
        out = out.at[0].add(friction)
    if plant.joint_damping is not None:
        out = out + jnp.concatenate([jnp.zeros(1), plant.joint_damping * dq[1:]])
    return out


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


class DynamicsConstants(NamedTuple):
    """The position-independent parts of the dynamics, hoisted out of a time loop: ``m_tot``,
    the levers ``c`` and ``D`` (see the module docstring), the stiffnesses ``k``, gravity ``g``,
    and the plant itself for its optional terms (`Plant.joint_damping`, `cart_friction_force`)."""

    m_tot: jnp.ndarray
    c: jnp.ndarray
    D: jnp.ndarray
    k: jnp.ndarray
    g: jnp.ndarray
    plant: Plant


def dynamics_constants(plant: Plant) -> DynamicsConstants:
    c, D = _levers(plant)
    return DynamicsConstants(plant.cart_mass + jnp.sum(plant.link_masses), c, D, plant.joint_stiffness,
                             plant.gravity, plant)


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
    m_tot, c, D, k, g = consts.m_tot, consts.c, consts.D, consts.k, consts.g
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
    # spring (and damper) torques on θ, the cart's force less its friction
    tq = [-k[i] * th[i] for i in range(N)]
    if consts.plant.joint_damping is not None:
        tq = [t - consts.plant.joint_damping[i] * dth[i] for i, t in enumerate(tq)]
    friction = cart_friction_force(consts.plant, dq[0])
    cart = force if friction is None else force - friction
    gen = [cart] + [tq[j] - (tq[j + 1] if j + 1 < N else 0.0) for j in range(N)]   # T⁻ᵀ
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
