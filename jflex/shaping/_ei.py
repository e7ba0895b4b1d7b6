"""The EI family of robust shapers, solved from its defining conditions, and insensitivity bands.

Frequencies are ratios ``r = ω/ω_n`` of the design frequency; the vibration of a mode ``rω_n``
with the design damping ζ is eq. (31). An EI-family shaper is defined by where its vibration
curve V(r) touches zero and where it peaks at ``vtol``:

- **EI** (3 impulses, one damped period): a hump ``V = vtol, V′ = 0`` at r = 1 and a zero on
  each side;
- **two-hump EI** (4 impulses, 1.5 periods): a zero at r = 1, two humps at ``vtol`` and a zero
  outside each;
- **three-hump EI** (5 impulses, 2 periods): a hump at r = 1, two more humps and four zeros.

A zero is ``V_C = V_S = 0``, a hump ``V² = vtol², dV²/dr = 0``; with ``Σ A_i = 1`` the count of
equations equals the unknowns (amplitudes, times and the free frequencies). The undamped closed
forms start a pseudo-arclength continuation in ζ, so a damped shaper is solved, not read off a
fit.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ._shaper import Shaper, residual_vibration, validate_mode, vibration_components


def validate_vtol(vtol) -> float:
    v = float(vtol)
    if not (0 < v < 1):
        raise ValueError(f"vtol = {vtol} is invalid: a vibration limit in (0, 1) is accepted (0.05 = 5 %)")
    return v


def _undamped(kind: str, V: float):
    """Closed-form undamped amplitudes; times at half periods (in periods of ω_n)."""
    if kind == "ei":
        A = [(1 + V) / 4, (1 - V) / 2, (1 + V) / 4]
    elif kind == "2hump_ei":
        X = (V**2 * (np.sqrt(1 - V**2) + 1)) ** (1 / 3)
        a1 = (3 * X**2 + 2 * X + 3 * V**2) / (16 * X)
        A = [a1, 0.5 - a1, 0.5 - a1, a1]
    elif kind == "3hump_ei":
        a1 = (1 + 3 * V + 2 * np.sqrt(2 * V * (V + 1))) / 16
        a2 = (1 - V) / 4
        A = [a1, a2, 1 - 2 * (a1 + a2), a2, a1]
    else:
        raise ValueError(kind)
    A = np.asarray(A)
    return A, 0.5 * np.arange(A.size)


# (zero at the design point?, number of free zeros, number of free humps)
_SPEC = {"ei": (False, 2, 0), "2hump_ei": (True, 2, 2), "3hump_ei": (False, 4, 2)}


def _vc_vs(A, tau, r, zeta):
    """V_C, V_S of eq. (31) for the mode r·ω_n, with times τ in periods of ω_n (ω_n t = 2πτ)."""
    return vibration_components(Shaper(A, 2 * np.pi * tau), r, zeta)


def _v2(A, tau, r, zeta):
    c, s = _vc_vs(A, tau, r, zeta)
    return c * c + s * s


def _residual(x, zeta, vtol, kind, n):
    zero_at_1, nz, nh = _SPEC[kind]
    A = x[:n]
    tau = jnp.concatenate([jnp.zeros(1), x[n:2 * n - 1]])
    rz = x[2 * n - 1:2 * n - 1 + nz]
    rh = x[2 * n - 1 + nz:]
    eqs = [jnp.sum(A) - 1.0]
    if zero_at_1:
        eqs += list(_vc_vs(A, tau, 1.0, zeta))
    else:
        eqs += [_v2(A, tau, 1.0, zeta) - vtol**2, jax.grad(_v2, argnums=2)(A, tau, 1.0, zeta)]
    for r in rz:
        eqs += list(_vc_vs(A, tau, r, zeta))
    for r in rh:
        eqs += [_v2(A, tau, r, zeta) - vtol**2, jax.grad(_v2, argnums=2)(A, tau, r, zeta)]
    return jnp.stack(eqs)


def _special_points(A, tau, kind):
    """Free zeros and humps of the undamped curve, found on a grid and refined."""
    zero_at_1, nz, nh = _SPEC[kind]
    r = np.linspace(0.05, 1.95, 19001)
    V2 = np.asarray(jax.vmap(lambda rr: _v2(jnp.asarray(A), jnp.asarray(tau), rr, 0.0))(r))
    interior = np.arange(1, r.size - 1)
    mins = interior[(V2[interior] <= V2[interior - 1]) & (V2[interior] < V2[interior + 1])]
    maxs = interior[(V2[interior] >= V2[interior - 1]) & (V2[interior] > V2[interior + 1])]
    far = lambda idx: idx[np.abs(r[idx] - 1.0) > 1e-3]
    zeros = far(mins)
    humps = far(maxs)
    # keep the ones nearest to the design point
    zeros = zeros[np.argsort(np.abs(r[zeros] - 1))][:nz]
    humps = humps[np.argsort(np.abs(r[humps] - 1))][:nh]
    return np.sort(r[zeros]), np.sort(r[humps])


def _newton(res, jac, x, *args, iters: int = 60):
    """Gauss–Newton with backtracking on ``res(x, *args) = 0``; returns x and the max residual."""
    for _ in range(iters):
        F = res(x, *args)
        dx = jnp.linalg.lstsq(jac(x, *args), -F)[0]
        f0, t = float(jnp.sum(F**2)), 1.0
        while t > 1e-3 and not float(jnp.sum(res(x + t * dx, *args) ** 2)) < f0:
            t *= 0.5
        x = x + t * dx
        if float(jnp.max(jnp.abs(dx))) < 1e-13 or f0 < 1e-28:
            break
    return x, float(jnp.max(jnp.abs(res(x, *args))))


def _follow(res, x0, zeta):
    """Pseudo-arclength continuation of ``res(x, ζ) = 0`` from the undamped solution to ζ.

    The solution curve is followed by its arclength, not by ζ, so it passes the folds where a
    solution turns back in ζ (the three-hump EI's outermost zero makes an S near ζ = 0.2755 at
    5 %); the first point of the curve at ζ is returned.
    """
    J = jax.jit(jax.jacfwd(lambda y: res(y[:-1], y[-1])))

    def tangent(y, prev):
        t = np.linalg.svd(np.asarray(J(y)))[2][-1]
        return t * np.sign(t @ prev) if prev is not None else t * np.sign(t[-1])

    def corrector(y, y_p, t):       # on the curve, and on the plane through y_p normal to t
        return jnp.append(res(y[:-1], y[-1]), t @ (y - y_p))

    corr_res, corr_jac = jax.jit(corrector), jax.jit(jax.jacfwd(corrector))
    y = jnp.append(x0, 0.0)
    t, h = tangent(y, None), 0.005
    for _ in range(5000):          # a curve that never reaches ζ ends here (and fails the check)
        if not float(y[-1]) < zeta:
            break
        y_new, r = _newton(corr_res, corr_jac, y + h * t, y + h * t, jnp.asarray(t), iters=12)
        if not r < 1e-11:
            h *= 0.5
            if h < 1e-7:
                break
            continue
        if float(y_new[-1]) >= zeta:                       # crossed ζ: land on it exactly
            s = (zeta - float(y[-1])) / (float(y_new[-1]) - float(y[-1]))
            y = y + s * (y_new - y)
            break
        t, y, h = tangent(y_new, t), y_new, min(2 * h, 0.02)
    return _newton(jax.jit(res), jax.jit(jax.jacfwd(res)), y[:-1], zeta)


def ei_family(kind: str, omega_n, zeta, vtol=0.05) -> Shaper:
    """EI, two-hump or three-hump EI shaper for the mode (ω_n rad/s, ζ) at vibration limit vtol."""
    validate_mode(omega_n, zeta)
    vtol = validate_vtol(vtol)
    if kind not in _SPEC:
        raise ValueError(f"shaper '{kind}' is not in the EI family ({', '.join(_SPEC)})")
    A0, tau0 = _undamped(kind, vtol)
    n = A0.size
    rz, rh = _special_points(A0, tau0, kind)
    x0 = jnp.asarray(np.concatenate([A0, tau0[1:], rz, rh]))
    x, F = _follow(lambda x, z: _residual(x, z, vtol, kind, n), x0, float(zeta))
    A = np.asarray(x[:n])
    tau = np.concatenate([[0.0], np.asarray(x[n:2 * n - 1])])
    if not np.isfinite(F) or F > 1e-9 or np.any(A < -1e-12) or np.any(np.diff(tau) <= 0):
        raise ValueError(f"the {kind} shaper has no solution at zeta = {zeta}, vtol = {vtol} "
                         f"(residual {F:.2g}); try a smaller damping ratio or vtol")
    return Shaper(jnp.asarray(A), jnp.asarray(tau * 2 * np.pi / float(omega_n)))


def ei(omega_n, zeta, vtol=0.05) -> Shaper:
    return ei_family("ei", omega_n, zeta, vtol)


def two_hump_ei(omega_n, zeta, vtol=0.05) -> Shaper:
    return ei_family("2hump_ei", omega_n, zeta, vtol)


def three_hump_ei(omega_n, zeta, vtol=0.05) -> Shaper:
    return ei_family("3hump_ei", omega_n, zeta, vtol)


BAND_SEARCH_MAX = 3.0   # ω/ω_n: `insensitivity_band` searches up to here by default


def insensitivity_band(shaper: Shaper, omega_n, zeta, vtol=0.05, r_max: float = BAND_SEARCH_MAX):
    """Lowest and highest ω/ω_n around the design point where V ≤ vtol (damping ζ)."""
    vtol = validate_vtol(vtol)
    r = np.linspace(1e-3, r_max, 30001)
    V = np.asarray(residual_vibration(shaper, r * omega_n, zeta))
    ok = V <= vtol * (1 + 1e-9)
    i1 = int(np.argmin(np.abs(r - 1.0)))
    if not ok[i1]:
        return float("nan"), float("nan")
    lo = i1
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    hi = i1
    while hi < r.size - 1 and ok[hi + 1]:
        hi += 1
    return float(r[lo]), float(r[hi])
