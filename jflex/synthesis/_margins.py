"""Stability margins of the hybrid controller, with the loop broken at the plant input.

The controller from ``(r, y)`` to ``u`` (`controller_statespace`) is the reduced-order observer
and the gain: ``ẇ = (F − H K_u) w + H K₀ r + (G − H(K₀ + K_u L)) y``, ``u = −K_u w + K₀ r −
(K₀ + K_u L) y`` (K = [K₀, K_u]). Broken at the plant input, the loop is ``L = −K_y P`` with P the
plant from u to y and K_y the controller's y-to-u part (`loop_transfer`); with full-state feedback
it is ``K (sI − A)⁻¹ B``, whose phase margin LQR guarantees to be at least 60°.

`stability_margins` takes every crossover from `jflex.synthesis._loop_margins` (zeros of rational functions,
polished on the response), with python-control's conventions: the gain margin nearest 1 over the
phase crossovers, the phase margin smallest in size over the gain crossovers; the delay margin is
the smallest PM/ω over the gain crossovers; the disk margin is the balanced one,
``1 / max |S − ½|`` with ``S = 1/(1 + L)``, on a grid densified around every lightly damped pole;
and it says whether the closed loop is stable.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.optimize

from ._design import integral_plant
from ..plant._linear import linearize
from ..numerics._loop_algebra import HeldPlant, held_plant, observer_feedback, regulated_plant, zoh_observer_matrices
from ._loop_margins import as_loop, closed_loop_stable, crossings, response, select


def _matrices(design, model=None):
    model = linearize(design.plant) if model is None else model
    A, B = np.asarray(model.A), np.asarray(model.B).reshape(-1, 1)
    K = np.asarray(design.K)
    o = design.observer
    L, F, G, H = (np.asarray(v) for v in (o.L, o.F, o.G, o.H))
    return A, B, K, L, F, G.reshape(-1, 1), H.reshape(-1, 1)


class StateMatrices(NamedTuple):
    """``(A, B, C, D)`` of a linear system (NumPy), what python-control's ``ss`` is made of."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def _with_integral(c: StateMatrices, force, Ki, step: float, integrator: float) -> StateMatrices:
    """The controller ``c`` with integral action: the state ξ appended, ``ξ̇ = y − r`` (or
    ``ξ⁺ = ξ + T (y − r)``: ``step`` 1 or T, ``integrator`` 0 or 1 on its diagonal), the force,
    which enters the state along ``force``, gaining ``−K_i ξ``. The inputs are ``(r, y)`` or ``y``."""
    if Ki is None:
        return c
    m, n_in = c.A.shape[0], c.B.shape[1]
    A = np.block([[c.A, -force * Ki], [np.zeros((1, m)), np.full((1, 1), integrator)]])
    B = np.vstack([c.B, [[-step, step]] if n_in == 2 else [[step]]])
    return StateMatrices(A, B, np.hstack([c.C, [[-Ki]]]), c.D)


def _controller_matrices(design, model=None, sample_period: float | None = None) -> StateMatrices:
    """The controller from ``(r, y)`` to ``u`` (see `controller_statespace`)."""
    A, B, K, L, F, G, H = _matrices(design, model)
    K0, Ku = K[0], K[1:].reshape(1, -1)
    ky = -float(observer_feedback(K, L, np.eye(1, A.shape[0])[0])[0][0])   # the law's gain on y
    D = np.array([[K0, -ky]])
    Ki = None if design.Ki is None else float(design.Ki)
    if sample_period is None:
        return _with_integral(StateMatrices(F - H @ Ku, np.hstack([H * K0, G - H * ky]), -Ku, D), H, Ki, 1.0, 0.0)
    T = float(sample_period)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"sample_period = {sample_period!r} is invalid: a positive number of seconds")
    Phi, Gy, Gu = zoh_observer_matrices(F, G, H, T)
    return _with_integral(StateMatrices(Phi - Gu @ Ku, np.hstack([Gu * K0, Gy - Gu * ky]), -Ku, D), Gu, Ki, T, 1.0)


def controller_statespace(design, model=None, sample_period: float | None = None):
    """The hybrid controller as a ``control.StateSpace`` from ``(r, y)`` to ``u`` (observer state
    w): continuous, or with ``sample_period`` (s) the digital one, its observer discretised by a
    zero-order hold (``w⁺ = Φ w + Γ_y y + Γ_u u``, as `jflex.numerics._loop_algebra.zoh_observer`)."""
    import control

    dt = [] if sample_period is None else [float(sample_period)]
    return control.ss(*_controller_matrices(design, model, sample_period), *dt, inputs=["r", "y"], outputs=["u"])


def _loop_matrices(design, model=None, observer: bool = True) -> StateMatrices:
    """The loop broken at the plant input (see `loop_transfer`)."""
    A, B, K, L, F, G, H = _matrices(design, model)
    if not observer and design.Ki is not None:      # the integral is the controller's: full-state on (x, ξ)
        A_a, B_a = (np.asarray(v) for v in integral_plant(A, B))
        return StateMatrices(A_a, B_a, np.append(K, float(design.Ki)).reshape(1, -1), np.zeros((1, 1)))
    if not observer:
        return StateMatrices(A, B, K.reshape(1, -1), np.zeros((1, 1)))
    Ac, Bc, Cc, Dc = _controller_matrices(design, model)
    By, Dy = Bc[:, 1:2], Dc[:, 1:2]
    Cp = np.zeros((1, A.shape[0]))
    Cp[0, 0] = 1.0
    AL = np.block([[A, np.zeros((A.shape[0], Ac.shape[0]))], [By @ Cp, Ac]])
    BL = np.vstack([B, np.zeros((Ac.shape[0], 1))])
    return StateMatrices(AL, BL, -np.hstack([Dy @ Cp, Cc]), np.zeros((1, 1)))


def loop_transfer(design, model=None, observer: bool = True):
    """The loop broken at the plant input, as a ``control.StateSpace`` (``1 + L`` is the return
    difference): through the observer, or (``observer=False``) with full-state feedback."""
    import control

    return control.ss(*_loop_matrices(design, model, observer))


def _grid(A, dt: float = 0.0) -> np.ndarray:
    """A log grid (up to π/T for a discrete loop), densified around every lightly damped pole,
    never on an undamped one (the open-loop plant has poles on the imaginary axis: there the
    response is infinite)."""
    eig = np.linalg.eigvals(A) if A.size else np.array([], dtype=complex)
    if dt:
        eig = np.log(eig[np.abs(eig) > 0].astype(complex)) / dt     # the poles' continuous equivalents
    top = np.pi / dt if dt else 1e5
    w = np.logspace(-3, np.log10(top), 40001)
    for lam in eig:
        if lam.imag > 0 and abs(lam.real) < 0.2 * abs(lam):   # a resonance: resolve its peak
            half = max(50 * abs(lam.real), 1e-4 * abs(lam))
            w = np.concatenate([w, np.linspace(lam.imag - half, lam.imag + half, 4000)])
    w = np.unique(w[(w > 0) & (w <= top)])
    axis = np.abs(eig[np.abs(eig.real) <= 1e-12 * np.maximum(np.abs(eig), 1.0)].imag)
    if axis.size:
        w = w[np.min(np.abs(w[:, None] - axis[None, :]), axis=1) > 1e-9 * np.maximum(w, 1.0)]
    return w


def _response_on_grid(loop, w):
    """L on many frequencies through the modal form (O(n) a point), checked against direct solves
    on 64 of them; by solves everywhere when the check misses by more than 1e-9 relative (the
    eigenvectors too ill-conditioned for the modal form)."""
    A, B, C, D = loop.A, loop.B, loop.C, loop.D
    if A.size == 0:
        return np.full(w.shape, D[0, 0], dtype=complex)
    lam, V = np.linalg.eig(A)
    s = np.exp(1j * w * loop.dt) if loop.dt else 1j * w
    with np.errstate(all="ignore"):
        r = (C @ V)[0] * np.linalg.solve(V, B)[:, 0]            # residues
        fast = (r[None, :] / (s[:, None] - lam[None, :])).sum(axis=1) + D[0, 0]
    probe = np.unique(np.linspace(0, w.size - 1, 64).astype(int))
    exact = response(loop, w[probe])
    if np.all(np.isfinite(fast)) and np.all(np.abs(fast[probe] - exact) <= 1e-9 * np.maximum(np.abs(exact), 1e-300)):
        return fast
    return response(loop, w)


def stability_margins(sys) -> dict:
    """``gain_margin_db``, ``phase_margin_deg``, ``delay_margin_s``, ``disk_margin``,
    ``stability_margin`` (min |1 + L|) and their frequencies (rad/s) of a SISO loop ``sys``
    (anything with ``A, B, C, D``; discrete when it has a nonzero ``dt``), with
    ``closed_loop_stable``: whether the loop is stable in negative unity feedback (when it is
    not, no margin holds). Crossovers and stability-margin points are python-control's
    (`jflex.synthesis._loop_margins`)."""
    loop = as_loop(sys.A, sys.B, sys.C, sys.D, getattr(sys, "dt", 0.0))
    c = crossings(loop)
    gm, pm, sm, wpc, wgc, wms = select(c)
    out = {"gain_margin_db": float(20 * np.log10(gm)) if np.isfinite(gm) else float("inf"),
           "phase_crossover_rad_s": None if np.isnan(wpc) else wpc,
           "phase_margin_deg": pm, "crossover_rad_s": None if np.isnan(wgc) else wgc,
           "delay_margin_s": float("inf"),
           "stability_margin": sm, "stability_margin_rad_s": None if np.isnan(wms) else wms,
           "closed_loop_stable": closed_loop_stable(loop)}
    if c.pm.size:
        delays = np.radians(c.pm) / c.wgc
        out["delay_margin_s"] = float(np.min(np.where(delays > 0, delays, np.inf))) if np.any(c.pm > 0) else 0.0
    w = _grid(loop.A, loop.dt)
    out["disk_margin"] = _disk_margin(loop, w, _response_on_grid(loop, w))
    return out


def _disk_margin(loop, w, Lw) -> float:
    """``1 / max_ω |S − ½|``, the grid's maximum refined by a bounded search around it."""
    dev = np.abs(1.0 / (1.0 + Lw) - 0.5)
    i = int(np.nanargmax(dev))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    res = scipy.optimize.minimize_scalar(lambda x: -abs(1.0 / (1.0 + response(loop, x)[0]) - 0.5),
                                         bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * hi})
    return float(1.0 / max(dev[i], -res.fun))


def margins(design, model=None) -> dict:
    """``{"observer": …, "state_feedback": …}``, each `stability_margins` of its loop."""
    # on the matrices themselves: python-control's import alone costs about 1.4 s of a CLI run
    return {"observer": stability_margins(_loop_matrices(design, model, observer=True)),
            "state_feedback": stability_margins(_loop_matrices(design, model, observer=False))}


class SampledMatrices(NamedTuple):
    """``(A, B, C, D)`` of a discrete-time system and its sample period ``dt`` (s)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float


def _sampled_controller(design, model, period: float, delay: float, method: str) -> StateMatrices:
    """The digital controller from y to u at its samples: emulation (the continuous design's
    observer held over the period, fed the computed force) or the law designed for the rate
    (`jflex.synthesis._discrete_design`; its state ``(w, u₋)``)."""
    if method != "discrete":
        Ac, Bc, Cc, Dc = _controller_matrices(design, model, period)
        return StateMatrices(Ac, Bc[:, 1:], Cc, Dc[:, 1:])
    from ._discrete_design import checked_discrete_law

    law = checked_discrete_law(design, period, delay, model.A, model.B)
    K, Ku, H1 = np.asarray(law.K), float(law.Ku), np.asarray(law.H1).reshape(-1, 1)
    L, F, G, H = (np.asarray(v) for v in law.observer)
    G, H = G.reshape(-1, 1), H.reshape(-1, 1)
    kw = K[1:].reshape(1, -1)
    ky = K[0] + float(kw[0] @ L)
    Cc, Dc = np.hstack([-kw, [[-Ku]]]), np.array([[-ky]])          # u = Cc (w, u₋) + Dc y
    Ac = np.vstack([np.hstack([F, H1]) + H @ Cc, Cc])
    Bc = np.vstack([G + H @ Dc, Dc])
    Ki = None if law.Ki is None else float(law.Ki)       # the force enters w along H and u₋ itself
    return _with_integral(StateMatrices(Ac, Bc, Cc, Dc), np.vstack([H, [[1.0]]]), Ki, period, 1.0)


def sampled_loop_transfer(design, model=None, period: float = 0.0, delay: float = 0.0,
                          method: str = "emulation") -> SampledMatrices:
    """The sampled loop broken at the plant input, from the computed force to minus the next one
    (discrete, at the samples): the plant held over the period with the delay (its state
    ``(x, u₋)``) and the digital controller (`_sampled_controller`)."""
    model = linearize(design.plant) if model is None else model
    T = float(period)
    hp = held_plant(model.A, model.B, T, float(delay))
    nx = hp.Phi.shape[0]
    Ap, Bp = regulated_plant(HeldPlant(*(np.asarray(v) for v in hp)), T, False, np)   # the state (x, u₋)
    Cp = np.eye(1, nx + 1)
    Ac, Bc, Cc, Dc = _sampled_controller(design, model, T, float(delay), method)
    AL = np.block([[Ap, np.zeros((nx + 1, Ac.shape[0]))], [Bc @ Cp, Ac]])
    BL = np.vstack([Bp, np.zeros((Ac.shape[0], 1))])
    return SampledMatrices(AL, BL, -np.hstack([Dc @ Cp, Cc]), np.zeros((1, 1)), T)


def sampled_margins(design, model=None, period: float = 0.0, delay: float = 0.0, method: str = "emulation") -> dict:
    """`stability_margins` of `sampled_loop_transfer` (the observer-based digital loop)."""
    return stability_margins(sampled_loop_transfer(design, model, period, delay, method))
