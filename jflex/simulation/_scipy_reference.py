"""A tight SciPy reference for the closed loop: ``solve_ivp`` (DOP853) between impulse times.

Independent of jflex's integrator and of its controller code: the closed-loop right-hand side
is written again here with NumPy (only the plant's forward dynamics is shared, itself checked
against automatic differentiation of the Lagrangian). The reference input is integrated
segment by segment between the shaper's impulse times, so its jumps are exact, and peaks are
read from the dense output on a fine grid.
"""

from __future__ import annotations

import jax
import numpy as np
from scipy.integrate import solve_ivp

from ..plant._linear import linearize
from ..plant._plant import forward_dynamics
from ._reference import STEP, Reference, command


def _compensator(compensation):
    """``(u, v) -> (the force with compensation, the force the observer is fed)`` of a `jflex.Compensation`
    (its numbers read here) at the velocity ``v``."""
    if compensation is None:
        return lambda u, v: (u, u)
    g, cv, fc, vs = (float(getattr(compensation, k)) for k in ("gain", "viscous", "coulomb", "velocity"))

    def apply(u, v):
        coulomb = fc * np.tanh(v / vs)
        u = u + g * (cv * v + coulomb)
        return u, u - coulomb

    return apply


def _full_state_loop(design):
    """``(A − BK, b)`` of the design model under full-state feedback (without any integral
    action), ``b`` the input of the shaped step through the gain."""
    model = linearize(design.plant)
    A, b, K = np.asarray(model.A), np.asarray(model.B)[:, 0], np.asarray(design.K)
    return A - np.outer(b, K), b


def reference_rollout(plant, design, reference: Reference, *, t_final: float, observer: bool = True,
                      rtol: float = 1e-10, atol: float = 1e-12, grid: float = 2e-5, method="DOP853",
                      initial_angles=None, accelerations=None, compensation=None, saturation: float = 0.0):
    """Integrate the closed loop tightly; returns a dict of peaks (SI, radians) and ``t_s``.

    ``accelerations(q, dq, u) -> q̈`` replaces the plant's dynamics (a test's own derivation);
    by default jflex's `forward_dynamics` of ``plant``. ``compensation`` (a `jflex.Compensation`,
    its numbers read here) adds ``g·(ĉ_v v + F̂_c tanh(v / v̂_s))`` to the force, ``v`` the estimated
    cart velocity or, in "nominal", that of the design model's full-state loop, integrated here
    as six more states; the observer is fed the force less ``F̂_c tanh(v / v̂_s)``. A design
    with integral action (``design.Ki``) adds ``−K_i ξ``, ``ξ̇ = e = x − r`` (gated by
    ``exp(−(e/band)²)`` with ``design.integral_band``). ``saturation`` (N, 0 =
    none) clips the force, and ξ stands still while it does.

    Keys: ``q_max`` (n,), ``dq_max`` (n,), ``u_max``, ``t_settle``, ``nfev``, ``z_final`` (the
    plant's and observer's state at ``t_final``).
    """
    n = plant.n_dof
    nx = 2 * n
    K = np.asarray(design.K)
    L, F, G, H = (np.asarray(a) for a in design.observer)
    fd = jax.jit(lambda q, dq, u: forward_dynamics(plant, q, dq, u)) if accelerations is None else accelerations
    A_i = np.asarray(reference.shaper.amplitudes)
    t_i = np.asarray(reference.shaper.times)
    move = float(reference.move)
    cmd = jax.jit(lambda t: command(reference, t))
    m_tot = float(design.plant.cart_mass + np.sum(design.plant.link_masses))
    compensate = _compensator(compensation)
    nominal = compensation is not None and compensation.mode == "nominal"
    A_cl, b_n = _full_state_loop(design)
    nd = design.plant.n_dof
    ki = None if design.Ki is None else float(design.Ki)
    nz = nx + K.shape[0] - 1 + (ki is not None)     # the plant, the observer, ξ

    def r_step(t, after):
        on = (t_i <= t) if after else (t_i < t)
        return move * float(np.sum(A_i * on))

    def u_ref(t, after):
        if reference.kind == STEP:
            return K[0] * r_step(t, after)
        r, dr, ddr = (float(v) for v in cmd(t))
        return m_tot * ddr + K[0] * r + K[n] * dr   # inverse dynamics at the upright pole

    def forces(t, z, after=True):
        """(the applied force, the force the observer is fed, whether the limit cut it)"""
        x, w = z[:nx], z[nx:nx + K.shape[0] - 1]
        x_hat = np.concatenate([[x[0]], L * x[0] + w]) if observer else x
        # "nominal": the design model's velocity; for a smooth reference ṙ (the feedforward follows it)
        v = (z[nz + nd] if reference.kind == STEP else float(cmd(t)[1])) if nominal else x_hat[nd]
        integral = 0.0 if ki is None else ki * z[nz - 1]
        u, u_obs = compensate(u_ref(t, after) - K @ x_hat - integral, v)
        if saturation and abs(u) > saturation:
            u_sat = float(np.clip(u, -saturation, saturation))
            return u_sat, u_obs + (u_sat - u), True
        return u, u_obs, False

    def control(t, z, after=True):
        return forces(t, z, after)[0]

    def rhs(t, z, after):
        x, w = z[:nx], z[nx:nx + K.shape[0] - 1]
        u, u_obs, saturated = forces(t, z, after)
        ddq = np.asarray(fd(x[:n], x[n:], u))
        dw = F @ w + G * x[0] + H * u_obs
        e = x[0] - r_step(t, after)
        gate = 1.0 if design.integral_band is None else np.exp(-(e / float(design.integral_band)) ** 2)
        dxi = [] if ki is None else [0.0 if saturated else e * gate]
        if not nominal:
            return np.concatenate([x[n:], ddq, dw, dxi])
        return np.concatenate([x[n:], ddq, dw, dxi, A_cl @ z[nz:] + b_n * u_ref(t, after)])

    breaks = np.unique(np.concatenate([[0.0], t_i[(t_i > 0) & (t_i < t_final)], [t_final]])) \
        if reference.kind == STEP else np.array([0.0, t_final])
    z = np.zeros(nz + (A_cl.shape[0] if nominal else 0))
    if initial_angles is not None:
        z[1:n] = initial_angles
    return _integrate(lambda t, z: rhs(t, z, True), lambda t, z: control(t, z, True), z, breaks, n, move,
                      dict(method=method, rtol=rtol, atol=atol), grid)


def _integrate(rhs, control, z, breaks, n: int, target: float, solver: dict, grid: float) -> dict:
    """The loop integrated segment by segment between ``breaks`` from ``z``; the peaks (of q,
    q̇ on a ``grid`` of the dense output, of u on every tenth point of it) and the settling time."""
    nx = 2 * n
    q_max, dq_max, u_max = np.abs(z[:n]).copy(), np.zeros(n), 0.0
    t_set, nfev = 0.0, 0
    for a, b in zip(breaks[:-1], breaks[1:]):
        sol = solve_ivp(rhs, (a, b), z, dense_output=True, **solver)
        nfev += sol.nfev
        ts = np.linspace(a, b, max(2, int(np.ceil((b - a) / grid)) + 1))
        Z = sol.sol(ts)
        q_max = np.maximum(q_max, np.max(np.abs(Z[:n]), axis=1))
        dq_max = np.maximum(dq_max, np.max(np.abs(Z[n:nx]), axis=1))
        u_seg = [abs(control(ts[j] if j else a, Z[:, j])) for j in range(0, ts.size, 10)]
        u_max = max(u_max, max(u_seg), abs(control(a, Z[:, 0])))
        viol = (np.abs(Z[0] - target) > 0.01) | (np.abs(Z[1]) > np.deg2rad(0.25))
        if np.any(viol):
            t_set = max(t_set, ts[np.nonzero(viol)[0][-1]])
        z = sol.y[:, -1]
    return {"q_max": q_max, "dq_max": dq_max, "u_max": u_max, "t_settle": t_set, "nfev": nfev, "z_final": z}
