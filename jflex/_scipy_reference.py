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

from ._plant import forward_dynamics
from ._reference import STEP, Reference, command


def reference_rollout(plant, design, reference: Reference, *, t_final: float, observer: bool = True,
                      rtol: float = 1e-10, atol: float = 1e-12, grid: float = 2e-5, method="DOP853",
                      initial_angles=None, accelerations=None):
    """Integrate the closed loop tightly; returns a dict of peaks (SI, radians) and ``t_s``.

    ``accelerations(q, dq, u) -> q̈`` replaces the plant's dynamics (a test's own derivation);
    by default jflex's `forward_dynamics` of ``plant``.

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

    def u_ref(t, after):
        if reference.kind == STEP:
            on = (t_i <= t) if after else (t_i < t)
            return K[0] * move * float(np.sum(A_i * on))
        r, dr, ddr = (float(v) for v in cmd(t))
        return m_tot * ddr + K[0] * r + K[n] * dr   # inverse dynamics at the upright pole

    def control(t, z, after=True):
        x, w = z[:nx], z[nx:]
        y = x[0]
        x_hat = np.concatenate([[y], L * y + w]) if observer else x
        return u_ref(t, after) - K @ x_hat

    def rhs(t, z, after):
        x, w = z[:nx], z[nx:]
        u = control(t, z, after)
        ddq = np.asarray(fd(x[:n], x[n:], u))
        dw = F @ w + G * x[0] + H * u
        return np.concatenate([x[n:], ddq, dw])

    breaks = np.unique(np.concatenate([[0.0], t_i[(t_i > 0) & (t_i < t_final)], [t_final]])) \
        if reference.kind == STEP else np.array([0.0, t_final])
    z = np.zeros(nx + nx - 1)
    if initial_angles is not None:
        z[1:n] = initial_angles
    q_max, dq_max, u_max = np.abs(z[:n]).copy(), np.zeros(n), 0.0
    t_set, target = 0.0, move
    nfev = 0
    for a, b in zip(breaks[:-1], breaks[1:]):
        sol = solve_ivp(lambda t, z: rhs(t, z, True), (a, b), z, method=method, rtol=rtol,
                        atol=atol, dense_output=True)
        nfev += sol.nfev
        ts = np.linspace(a, b, max(2, int(np.ceil((b - a) / grid)) + 1))
        Z = sol.sol(ts)
        q_max = np.maximum(q_max, np.max(np.abs(Z[:n]), axis=1))
        dq_max = np.maximum(dq_max, np.max(np.abs(Z[n:nx]), axis=1))
        u_seg = [abs(control(ts[j] if j else a, Z[:, j], True)) for j in range(0, ts.size, 10)]
        u_max = max(u_max, max(u_seg), abs(control(a, Z[:, 0], True)))
        viol = (np.abs(Z[0] - target) > 0.01) | (np.abs(Z[1]) > np.deg2rad(0.25))
        if np.any(viol):
            t_set = max(t_set, ts[np.nonzero(viol)[0][-1]])
        z = sol.y[:, -1]
    return {"q_max": q_max, "dq_max": dq_max, "u_max": u_max, "t_settle": t_set, "nfev": nfev, "z_final": z}
