"""An independent reference simulator of the cart-flexible-pole rig, in plain NumPy/SciPy.

It makes the "measured" records that jflex's identification must fit, so it shares no code with
jflex: the equations of motion are derived here by Kane's method (point-mass Jacobians and
velocity-product terms written out analytically), not taken from jflex's Lagrangian.

Plant (SI units, radians): q = (x, θ1, …, θN); x the cart position (m), θ1 the angle of link 1
from the upward vertical, θi (i ≥ 2) the angle of link i relative to link i−1; absolute angles
φi = θ1 + … + θi. Link i is a massless rod of length l_i with a point mass m_i at its midpoint;
torsional spring k_i on θi; gravity g downward; a horizontal force u (N) on the cart of mass M.
Non-conservative generalised forces: [u − c_v ẋ − F(ẋ) tanh(ẋ/v_s), −c_1 θ̇1, …, −c_N θ̇N], with the
Coulomb level F(ẋ) = F_c + (F_s − F_c) exp(−(ẋ/v_st)²) raised near rest to the breakaway force F_s
(the Stribeck term; F_s = 0: none, F = F_c).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp


class RigParams(NamedTuple):
    """Physical parameters (kg, m, N·m/rad, m/s², N·m·s/rad, N·s/m, N, m/s)."""

    cart_mass: float
    link_masses: np.ndarray
    link_lengths: np.ndarray
    joint_stiffness: np.ndarray
    gravity: float = 9.8
    joint_damping: np.ndarray | None = None  # c_i on θ_i (N·m·s/rad); None: zeros
    cart_friction: float = 0.0  # viscous c_v (N·s/m)
    cart_coulomb: float = 0.0  # Coulomb level F_c (N)
    coulomb_velocity: float = 0.01  # tanh smoothing velocity v_s (m/s)
    cart_stiction: float = 0.0  # breakaway force F_s (N); 0: no Stribeck term
    stribeck_velocity: float = 0.02  # v_st (m/s)


PAPER = RigParams(1.0, np.array([0.05, 0.05]), np.array([1.0, 1.0]), np.array([5.0, 500.0]), 9.8)


class _Rig:
    """The parameters as arrays, and the Newton–Euler / Kane dynamics built from them."""

    def __init__(self, p: RigParams):
        self.p = p
        self.m = np.asarray(p.link_masses, dtype=float)
        l = np.asarray(p.link_lengths, dtype=float)
        self.n = n = self.m.size
        # a[i, j]: lever of absolute angle φ_j in the position of mass i (l_j for j < i, l_i/2 for j = i)
        self.a = np.tril(np.broadcast_to(l, (n, n)), -1) + np.diag(l / 2)
        self.tri = np.tril(np.ones((n, n)))  # ∂φ/∂θ: φ_j depends on θ_k for k ≤ j
        self.k = np.asarray(p.joint_stiffness, dtype=float)
        self.c = np.zeros(n) if p.joint_damping is None else np.asarray(p.joint_damping, dtype=float)
        self.m2 = np.concatenate([self.m, self.m])  # mass of each stacked row (x rows, then y rows)
        self.weight = np.concatenate([np.zeros(n), np.full(n, float(p.gravity))])  # g on the y rows

    def positions(self, q) -> np.ndarray:
        """(N, 2): horizontal and vertical position (m) of each point mass."""
        phi = self.tri @ q[1:]
        return np.stack([q[0] + self.a @ np.sin(phi), self.a @ np.cos(phi)], axis=1)

    def kinematics(self, q, dq):
        """Stacked Jacobian J (2N, N+1) = [∂x_i/∂q; ∂y_i/∂q] and velocity products J̇q̇ (2N,)."""
        n = self.n
        phi, dphi = self.tri @ q[1:], self.tri @ dq[1:]
        ac, as_ = self.a * np.cos(phi), self.a * np.sin(phi)
        jac = np.zeros((2 * n, n + 1))
        jac[:n, 0] = 1.0  # the cart carries every mass horizontally
        jac[:n, 1:] = ac @ self.tri  # ∂x_i/∂φ_j = a_ij cos φ_j, chained through ∂φ/∂θ
        jac[n:, 1:] = -as_ @ self.tri  # ∂y_i/∂φ_j = −a_ij sin φ_j
        # d/dt of the velocity (a_ij cos φ_j φ̇_j, −a_ij sin φ_j φ̇_j) at q̈ = 0: −a_ij φ̇_j² (sin φ_j, cos φ_j)
        w = dphi**2
        return jac, -np.concatenate([as_ @ w, ac @ w])

    def mass(self, jac) -> np.ndarray:
        """M(q) = M e_x e_xᵀ + Σ m_i J_iᵀ J_i."""
        mm = jac.T @ (self.m2[:, None] * jac)
        mm[0, 0] += self.p.cart_mass
        return mm

    def accelerations(self, q, dq, u) -> np.ndarray:
        """q̈ from M q̈ = Q_nc − h, h = Σ m_i J_iᵀ(J̇_i q̇ + g e_y) + (0, k θ)."""
        p = self.p
        jac, vel_products = self.kinematics(q, dq)
        h = jac.T @ (self.m2 * (vel_products + self.weight))
        h[1:] += self.k * q[1:]
        q_nc = np.empty(self.n + 1)
        level = p.cart_coulomb
        if p.cart_stiction:
            level += (p.cart_stiction - p.cart_coulomb) * np.exp(-((dq[0] / p.stribeck_velocity) ** 2))
        q_nc[0] = u - p.cart_friction * dq[0] - level * np.tanh(dq[0] / p.coulomb_velocity)
        q_nc[1:] = -self.c * dq[1:]
        return np.linalg.solve(self.mass(jac), q_nc - h)

    def step(self, state, u, period, rtol, atol) -> np.ndarray:
        """The state (q, q̇) after `period` s under the constant force u (N)."""
        n1 = self.n + 1

        def rhs(_t, y):
            return np.concatenate([y[n1:], self.accelerations(y[:n1], y[n1:], u)])

        sol = solve_ivp(rhs, (0.0, period), state, method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"rig integration failed: {sol.message}")
        return sol.y[:, -1]

    def start(self, x0) -> np.ndarray:
        return np.zeros(2 * (self.n + 1)) if x0 is None else np.array(x0, dtype=float)


def positions(p: RigParams, q) -> np.ndarray:
    """(N, 2) horizontal and vertical positions (m) of the link point masses."""
    return _Rig(p).positions(np.asarray(q, dtype=float))


def mass_matrix(p: RigParams, q) -> np.ndarray:
    """M(q), shape (N+1, N+1) (kg, kg·m, kg·m²)."""
    q = np.asarray(q, dtype=float)
    rig = _Rig(p)
    return rig.mass(rig.kinematics(q, np.zeros_like(q))[0])


def accelerations(p: RigParams, q, dq, u) -> np.ndarray:
    """q̈ (m/s², rad/s²), shape (N+1,), at state (q, q̇) under the cart force u (N)."""
    return _Rig(p).accelerations(np.asarray(q, dtype=float), np.asarray(dq, dtype=float), float(u))


def energy(p: RigParams, q, dq) -> float:
    """T + V (J): kinetic ½ q̇ᵀMq̇, gravity Σ m_i g y_i, springs ½ Σ k_i θ_i²."""
    q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    rig = _Rig(p)
    kinetic = 0.5 * dq @ rig.mass(rig.kinematics(q, dq)[0]) @ dq
    gravity = p.gravity * rig.m @ rig.positions(q)[:, 1]
    return float(kinetic + gravity + 0.5 * rig.k @ q[1:] ** 2)


def simulate_forced(p: RigParams, u_samples, sample_period, x0=None, rtol=1e-10, atol=1e-12) -> np.ndarray:
    """States (K+1, 2(N+1)) at t_k = k·T under u_samples[k] (N) held over [kT, (k+1)T), from x0 (rest)."""
    rig = _Rig(p)
    states = [rig.start(x0)]
    for u in np.asarray(u_samples, dtype=float):
        states.append(rig.step(states[-1], u, sample_period, rtol, atol))
    return np.array(states)


def simulate_pd(p: RigParams, u_exc, sample_period, kp, kd, x0=None, rtol=1e-10, atol=1e-12):
    """Digital cart-position loop: u_k = u_exc[k] − kp·x_k − kd·ẋ_k (N; kp N/m, kd N·s/m), held per sample.

    Returns (states (K+1, 2(N+1)) at the samples, applied force u (K,))."""
    rig = _Rig(p)
    states, applied = [rig.start(x0)], []
    for ue in np.asarray(u_exc, dtype=float):
        u = ue - kp * states[-1][0] - kd * states[-1][rig.n + 1]
        applied.append(u)
        states.append(rig.step(states[-1], u, sample_period, rtol, atol))
    return np.array(states), np.array(applied)


def record(p: RigParams, signal_u, sample_period, seed, x_noise=1e-5, encoder=0.0, theta_noise=0.0,
           outputs=("x",), pd=None) -> dict:
    """A "measured" record {"time", "u", *outputs}, each (K,), at t_k = k·T, k = 0..K−1.

    signal_u is the force (forced run) or, with pd=(kp, kd), the PD loop's excitation; "u" is the
    applied force. "x" (m) gets Gaussian noise of std x_noise (m), then the encoder quantum (m, if
    > 0); "thetaI" (relative angle θ_I, rad) gets Gaussian noise of std theta_noise (rad)."""
    if pd is None:
        u = np.asarray(signal_u, dtype=float)
        states = simulate_forced(p, u, sample_period)
    else:
        states, u = simulate_pd(p, signal_u, sample_period, *pd)
    states, k, n = states[:-1], u.size, np.asarray(p.link_masses).size
    rng = np.random.default_rng(seed)
    rec = {"time": np.arange(k) * float(sample_period), "u": u}
    for name in outputs:
        if name == "x":
            x = states[:, 0] + rng.normal(0.0, x_noise, k)
            rec["x"] = np.round(x / encoder) * encoder if encoder > 0 else x
        elif name.startswith("theta") and name[5:].isdigit() and 1 <= int(name[5:]) <= n:
            rec[name] = states[:, int(name[5:])] + rng.normal(0.0, theta_noise, k)
        else:
            raise ValueError(f"unknown output {name!r}: use 'x' or 'theta1'..'theta{n}'")
    return rec


def write_csv(path, rec: dict, comment: str = "") -> None:
    """CSV: optional "# comment" line, header "time,u,<outputs>", one row per sample ("%.17g")."""
    names = ["time", "u"] + [name for name in rec if name not in ("time", "u")]
    with open(path, "w") as f:
        if comment:
            f.write(f"# {comment}\n")
        f.write(",".join(names) + "\n")
        np.savetxt(f, np.column_stack([rec[name] for name in names]), fmt="%.17g", delimiter=",")
