"""Robust input shapers designed by gradient: the shortest non-negative shaper whose residual
vibration stays at or below ``vtol`` over a band of frequency error on every mode, and the dual
(the widest band at a given duration).

**Method.** (1) *Global search* (optax Adam, many random starts under ``vmap``): at a trial
duration T, minimise a soft maximum of ``V(ω)`` over the bands; bisection on T finds the
shortest duration the search can make feasible. (2) *Polish* (SciPy SLSQP with JAX
Jacobians): minimise T itself subject to ``V(ω_j) ≤ vtol`` on the band grid, amplitudes ≥ 0
summing to 1, from the best starts. (3) *Verification* on a dense grid (4001 points a band);
frequencies that violate it join the constraint grid and the polish repeats. The reported
``max_vibration_in_band`` is the dense-grid value, never the optimiser's.

Shapers are `jflex.Shaper` (times from 0, amplitudes summing to 1). Frequencies in rad/s;
bands as ratios of ω_n.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.scipy.special import logsumexp

from ._ei import validate_vtol
from ._shaper import Shaper, residual_vibration, validate_mode

DENSE = 4001


class RobustShaper(NamedTuple):
    shaper: Shaper
    duration: float               # s
    max_vibration_in_band: float  # dense-grid maximum over every band
    modes: tuple
    bands: tuple
    vtol: float


def validate_bands(modes, bands):
    """Modes ``[(ω_n, ζ)]`` and bands ``[(low, high)]`` (ratios of ω_n), one band a mode."""
    if len(modes) == 0:
        raise ValueError("a robust shaper needs at least one mode (ω_n, ζ)")
    if len(bands) != len(modes):
        raise ValueError(f"{len(modes)} mode(s) but {len(bands)} band(s): give one band (low, high) per mode")
    out_m, out_b = [], []
    for (w, z), (lo, hi) in zip(modes, bands):
        validate_mode(w, z)
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo >= hi:
            raise ValueError(f"band {lo:g}:{hi:g} is empty: LOW < HIGH (ratios of ω_n) is required")
        if lo <= 0:
            raise ValueError(f"band {lo:g}:{hi:g} is infeasible: it reaches ω ≤ 0, where no shaper "
                             f"reduces vibration (LOW > 0 is required)")
        out_m.append((float(w), float(z)))
        out_b.append((float(lo), float(hi)))
    return tuple(out_m), tuple(out_b)


def _grid(modes, bands, points: int):
    """``(ω, ζ)`` arrays of the band grids of every mode, concatenated."""
    w = np.concatenate([wn * np.linspace(lo, hi, points) for (wn, _), (lo, hi) in zip(modes, bands)])
    z = np.concatenate([np.full(points, zeta) for (_, zeta), _ in zip(modes, bands)])
    return w, z


def _vib(amps, times, w, z):
    """V at each (ω, ζ) (broadcast), the `residual_vibration` formula on raw arrays."""
    return residual_vibration(Shaper(amps, times), w, z)


def _unpack(theta, T):
    """Amplitudes (softmax) and times (0, T·sigmoid(interior), T) of the search parameters."""
    n = theta.shape[-1] // 2 + 1
    a, b = theta[..., :n], theta[..., n:]
    amps = jax.nn.softmax(a, axis=-1)
    times = T * jnp.concatenate([jnp.zeros(b.shape[:-1] + (1,)), jax.nn.sigmoid(b),
                                 jnp.ones(b.shape[:-1] + (1,))], axis=-1)
    return amps, times


def _search(T, w, z, n_impulses: int, starts: int, iters: int, key):
    """Best soft-minimax shaper of duration T over random starts: ``(peak V, theta)``."""
    dim = n_impulses + (n_impulses - 2)
    theta0 = jax.random.normal(key, (starts, dim))
    opt = optax.adam(optax.cosine_decay_schedule(0.1, iters, alpha=0.05))
    w, z = jnp.asarray(w), jnp.asarray(z)

    def peak(theta, tau):
        amps, times = _unpack(theta, T)
        V = _vib(amps, times, w, z)
        return tau * logsumexp(V / tau)

    def run(theta):
        state = opt.init(theta)

        def body(i, carry):
            theta, state = carry
            tau = 0.02 * (0.02 ** (i / iters))     # anneal the soft maximum towards the max
            g = jax.grad(peak)(theta, tau)
            upd, state = opt.update(g, state, theta)
            return optax.apply_updates(theta, upd), state

        theta, _ = jax.lax.fori_loop(0, iters, body, (theta, state))
        amps, times = _unpack(theta, T)
        return jnp.max(_vib(amps, times, w, z)), theta

    peaks, thetas = jax.vmap(run)(theta0)
    return peaks, thetas


_search_jit = jax.jit(_search, static_argnames=("n_impulses", "starts", "iters"))


def _polish(amps, times, w, z, vtol):
    """SLSQP on ``x = (T, s_interior, A)``: min T subject to ``V ≤ vtol`` on the grid.
    Returns ``(amps, times)``."""
    from scipy.optimize import minimize

    n = amps.size
    order = np.argsort(times)
    amps, times = np.asarray(amps)[order], np.asarray(times)[order]
    T0 = float(times[-1])
    x0 = np.concatenate([[T0], times[1:-1] / T0, amps])
    wj, zj = jnp.asarray(w), jnp.asarray(z)

    def split(x):
        T = x[0]
        t = jnp.concatenate([jnp.zeros(1), T * x[1:n - 1], T[None]])
        return x[n - 1:], t

    def cons(x):
        A, t = split(x)
        return vtol - _vib(A, t, wj, zj)

    cons_j = jax.jit(cons)
    jac_j = jax.jit(jax.jacfwd(cons))
    res = minimize(lambda x: x[0], x0, jac=lambda x: np.eye(x.size)[0], method="SLSQP",
                   bounds=[(1e-6, None)] + [(0.0, 1.0)] * (n - 2) + [(0.0, 1.0)] * n,
                   constraints=[{"type": "ineq", "fun": lambda x: np.asarray(cons_j(jnp.asarray(x))),
                                 "jac": lambda x: np.asarray(jac_j(jnp.asarray(x)))},
                                {"type": "eq", "fun": lambda x: np.sum(x[n - 1:]) - 1.0,
                                 "jac": lambda x: np.concatenate([np.zeros(n - 1), np.ones(n)])}],
                   options={"maxiter": 500, "ftol": 1e-12})
    A, t = split(jnp.asarray(res.x))
    A = np.clip(np.asarray(A), 0.0, None)
    return A / A.sum(), np.asarray(t)


def _dense_vib(A, t, modes, bands):
    """``(max V, V)`` on the dense grid of the bands (the verification)."""
    w, z = _grid(modes, bands, DENSE)
    V = np.asarray(_vib(jnp.asarray(A), jnp.asarray(t), jnp.asarray(w), jnp.asarray(z)))
    return float(V.max()), V


def _tidy(A, t):
    """Drop zero-amplitude impulses, merge coincident ones (within 1e-7 of the duration), sort
    by time, shift the first to t = 0."""
    keep = A > 1e-10
    A, t = A[keep], t[keep]
    o = np.argsort(t)
    A, t = A[o], t[o] - t[o][0]
    tol = 1e-7 * max(float(t[-1]), 1e-300)
    mA, mt = [A[0]], [t[0]]
    for a, ti in zip(A[1:], t[1:]):
        if ti - mt[-1] <= tol:
            mt[-1] = (mA[-1] * mt[-1] + a * ti) / (mA[-1] + a)
            mA[-1] += a
        else:
            mA.append(a)
            mt.append(ti)
    mA, mt = np.asarray(mA), np.asarray(mt)
    return Shaper(jnp.asarray(mA / mA.sum()), jnp.asarray(mt - mt[0]))


def shortest_shaper(modes, bands, vtol: float = 0.05, *, n_impulses: int | None = None,
                    starts: int = 64, iters: int = 800, seed: int = 0, grid_points: int = 81,
                    progress: bool = False) -> RobustShaper:
    """The shortest non-negative shaper with ``V ≤ vtol`` over every band.

    **Arguments:** ``modes`` ``[(ω_n rad/s, ζ)]``; ``bands`` ``[(low, high)]`` ratios of each ω_n;
    ``vtol``; ``n_impulses`` (default 3 + 2 per mode); random ``starts`` and Adam ``iters`` of
    the global search; ``grid_points`` per band for the constraints (the dense check uses 4001);
    ``progress`` a bar over the stages (11 searches on the duration, 4 polishes).
    """
    from ..io._progress import progress as progress_bar

    bar = progress_bar(SEARCHES + POLISHED, "shaper robust", "stage", progress)
    try:
        return _shortest(modes, bands, vtol, n_impulses, starts, iters, seed, grid_points,
                         (lambda: bar.update(1)) if bar is not None else (lambda: None))
    finally:
        if bar is not None:
            bar.close()


# the stages of `shortest_shaper`: the searches of the bisection on T, and the starts polished
SEARCHES, POLISHED = 11, 4


def _shortest(modes, bands, vtol, n_impulses, starts, iters, seed, grid_points, tick) -> RobustShaper:
    """The design in normalised frequency ω/ω₀ (ω₀ the lowest mode's): the vibration depends on
    ω·t alone, so the shaper of the modes scaled to ω₀ = 1 has its times scaled by 1/ω₀, and
    every tolerance of the search and the polish sees the same numbers at any ω₀."""
    vtol = validate_vtol(vtol)
    modes, bands = validate_bands(modes, bands)
    w0 = min(float(wn) for wn, _ in modes)
    unit = _shortest_normalised([(float(wn) / w0, zt) for wn, zt in modes], bands, vtol, n_impulses, starts, iters,
                                seed, grid_points, tick)
    s = Shaper(unit.shaper.amplitudes, unit.shaper.times / w0)
    return RobustShaper(s, unit.duration / w0, unit.max_vibration_in_band, modes, bands, vtol)


def _shortest_normalised(modes, bands, vtol, n_impulses, starts, iters, seed, grid_points, tick) -> RobustShaper:
    n_impulses = n_impulses or (3 + 2 * len(modes) + (2 if max(hi - lo for lo, hi in bands) > 0.7 else 0))
    w, z = _grid(modes, bands, grid_points)
    key = jax.random.PRNGKey(seed)
    # bisection on the duration with the global search (periods of the lowest damped mode)
    wd_min = min(wn * np.sqrt(1 - zt**2) for wn, zt in modes)
    period = 2 * np.pi / wd_min
    lo_T, hi_T = 0.25 * period, 4.0 * period * len(modes)
    peaks, thetas = _search_jit(hi_T, w, z, n_impulses=n_impulses, starts=starts, iters=iters, key=key)
    tick()
    if float(jnp.min(peaks)) > vtol:
        raise ValueError(f"the band is infeasible at vtol = {vtol:g}: no shaper up to {hi_T / period:.1f} periods "
                         f"of the lowest mode keeps V ≤ vtol over it (narrow the band or raise vtol)")
    best = (hi_T, peaks, thetas)
    for _ in range(SEARCHES - 1):
        mid = 0.5 * (lo_T + hi_T)
        peaks, thetas = _search_jit(mid, w, z, n_impulses=n_impulses, starts=starts, iters=iters, key=key)
        tick()
        if float(jnp.min(peaks)) <= vtol * 1.02:
            hi_T, best = mid, (mid, peaks, thetas)
        else:
            lo_T = mid
    T, peaks, thetas = best
    # polish the best few starts: minimise the duration under the grid constraints, verify densely
    result = None
    wd_all, zd_all = _grid(modes, bands, DENSE)
    for i in np.argsort(np.asarray(peaks))[:POLISHED]:
        A, t = (np.asarray(v) for v in _unpack(thetas[i], T))
        wg, zg = w.copy(), z.copy()
        for _ in range(6):
            A, t = _polish(A, t, wg, zg, vtol * (1 - 1e-6))
            vmax, Vd = _dense_vib(A, t, modes, bands)
            if vmax <= vtol * (1 + 1e-6):
                break
            bad = Vd > vtol
            wg, zg = np.concatenate([wg, wd_all[bad]]), np.concatenate([zg, zd_all[bad]])
        if vmax <= vtol * (1 + 1e-6) and (result is None or t.max() < result[1].max()):
            result = (A, t, vmax)
        tick()
    if result is None:
        raise ValueError(f"the robust design did not verify on the dense grid of its bands: try more random starts "
                         f"(--starts, now {starts}) or another --seed")
    s = _tidy(result[0], result[1])
    vmax = _dense_vib(np.asarray(s.amplitudes), np.asarray(s.times), modes, bands)[0]
    return RobustShaper(s, float(jnp.max(s.times)), vmax, modes, bands, vtol)


def _polish_width(amps, times, mode, T: float, vtol: float, w0: float, u):
    """SLSQP on ``x = (w, s_interior, A)`` at fixed duration T: max the width w of the band
    ``1 ± w/2`` with ``V ≤ vtol`` at its points ``1 + w·u`` (u in [−1/2, 1/2]).
    Returns ``(w, amps, times)``."""
    from scipy.optimize import minimize

    wn, zeta = mode
    n = amps.size
    order = np.argsort(times)
    amps, times = np.asarray(amps)[order], np.asarray(times)[order]
    u = jnp.asarray(u)
    x0 = np.concatenate([[w0], times[1:-1] / T, amps])

    def cons(x):
        t = jnp.concatenate([jnp.zeros(1), T * x[1:n - 1], jnp.full(1, T)])
        return vtol - _vib(x[n - 1:], t, wn * (1.0 + x[0] * u), zeta)

    cons_j, jac_j = jax.jit(cons), jax.jit(jax.jacfwd(cons))
    res = minimize(lambda x: -x[0], x0, jac=lambda x: -np.eye(x.size)[0], method="SLSQP",
                   bounds=[(0.0, 1.99)] + [(0.0, 1.0)] * (2 * n - 2),
                   constraints=[{"type": "ineq", "fun": lambda x: np.asarray(cons_j(jnp.asarray(x))),
                                 "jac": lambda x: np.asarray(jac_j(jnp.asarray(x)))},
                                {"type": "eq", "fun": lambda x: np.sum(x[n - 1:]) - 1.0,
                                 "jac": lambda x: np.concatenate([np.zeros(n - 1), np.ones(n)])}],
                   options={"maxiter": 500, "ftol": 1e-12})
    x = res.x
    A = np.clip(x[n - 1:], 0.0, None)
    t = np.concatenate([[0.0], T * x[1:n - 1], [T]])
    return float(x[0]), A / A.sum(), t


def widest_band(mode, duration: float, vtol: float = 0.05, *, n_impulses: int = 7, starts: int = 64,
                iters: int = 800, seed: int = 0, grid_points: int = 81) -> tuple[float, RobustShaper]:
    """The dual: the widest band ``1 ± w/2`` (ratios of ω_n) that a shaper of ``duration``
    seconds keeps at ``V ≤ vtol``. Bisection on w with the global search at that duration, then
    SLSQP maximises w itself; the band is verified on the dense grid (the width is reduced
    until it verifies). Returns ``(w, shaper)``."""
    vtol = validate_vtol(vtol)
    (mode,), _ = validate_bands([mode], [(0.5, 1.5)])
    if not duration > 0:
        raise ValueError(f"duration = {duration} is invalid: a positive duration (s) is required")
    key = jax.random.PRNGKey(seed)
    u = np.linspace(-0.5, 0.5, grid_points)
    wn, zeta = mode

    def search(w):
        return _search_jit(duration, wn * (1 + w * u), np.full(u.size, zeta), n_impulses=n_impulses,
                           starts=starts, iters=iters, key=key)

    lo, hi, best = 0.0, 1.99, None
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        peaks, thetas = search(mid)
        if float(jnp.min(peaks)) <= vtol:
            lo, best = mid, (peaks, thetas)
        else:
            hi = mid
    if best is None:
        raise ValueError(f"no band around ω_n fits a shaper of {duration:g} s at vtol = {vtol:g}")
    peaks, thetas = best
    out = None
    u_dense = np.linspace(-0.5, 0.5, DENSE)
    for i in np.argsort(np.asarray(peaks))[:4]:
        A, t = (np.asarray(v) for v in _unpack(thetas[i], duration))
        ug, w = u, lo
        for _ in range(6):    # points of the dense grid that violate join the constraints
            w, A, t = _polish_width(A, t, mode, duration, vtol * (1 - 1e-6), w, ug)
            vmax, Vd = _dense_vib(A, t, (mode,), ((1 - w / 2, 1 + w / 2),))
            if vmax <= vtol * (1 + 1e-6):
                break
            ug = np.concatenate([ug, u_dense[Vd > vtol]])
        for _ in range(39):   # if it still fails, shrink until the dense grid agrees
            if vmax <= vtol * (1 + 1e-6):
                break
            w *= 0.999
            vmax = _dense_vib(A, t, (mode,), ((1 - w / 2, 1 + w / 2),))[0]
        if vmax <= vtol * (1 + 1e-6) and (out is None or w > out[0]):
            out = (w, A, t, vmax)
    if out is None or out[0] < lo:
        out = (lo, *(np.asarray(v) for v in _unpack(thetas[int(np.argmin(np.asarray(peaks)))], duration)), None)
    w, A, t, _ = out
    s = _tidy(A, t)
    band = ((1 - w / 2, 1 + w / 2),)
    vmax = _dense_vib(np.asarray(s.amplitudes), np.asarray(s.times), (mode,), band)[0]
    return w, RobustShaper(s, float(jnp.max(s.times)), vmax, (mode,), band, vtol)
