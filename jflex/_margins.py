"""Stability margins of the hybrid controller, with the loop broken at the plant input.

The controller from ``(r, y)`` to ``u`` (`controller_statespace`) is the reduced-order observer
and the gain: ``ẇ = (F − H K_u) w + H K₀ r + (G − H(K₀ + K_u L)) y``, ``u = −K_u w + K₀ r −
(K₀ + K_u L) y`` (K = [K₀, K_u]). Broken at the plant input, the loop is ``L = −K_y P`` with P the
plant from u to y and K_y the controller's y-to-u part (`loop_transfer`); with full-state feedback
it is ``K (sI − A)⁻¹ B``, whose phase margin LQR guarantees to be at least 60°.

`stability_margins` finds the crossovers itself (a logarithmic grid densified around every
lightly damped pole, roots refined by Brent's method), with python-control's conventions: the
gain margin nearest 1 over the phase crossovers, the phase margin smallest in size over the gain
crossovers; the delay margin is the smallest PM/ω over the gain crossovers; the disk margin is
the balanced one, ``1 / max |S − ½|`` with ``S = 1/(1 + L)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.optimize

from ._linear import linearize
from ._sampling import zoh_observer_matrices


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


def _controller_matrices(design, model=None, sample_period: float | None = None) -> StateMatrices:
    """The controller from ``(r, y)`` to ``u`` (see `controller_statespace`)."""
    A, B, K, L, F, G, H = _matrices(design, model)
    K0, Ku = K[0], K[1:].reshape(1, -1)
    ky = K0 + float(Ku[0] @ L)
    D = np.array([[K0, -ky]])
    if sample_period is None:
        return StateMatrices(F - H @ Ku, np.hstack([H * K0, G - H * ky]), -Ku, D)
    T = float(sample_period)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"sample_period = {sample_period!r} is invalid: a positive number of seconds")
    Phi, Gy, Gu = zoh_observer_matrices(F, G, H, T)
    return StateMatrices(Phi - Gu @ Ku, np.hstack([Gu * K0, Gy - Gu * ky]), -Ku, D)


def controller_statespace(design, model=None, sample_period: float | None = None):
    """The hybrid controller as a ``control.StateSpace`` from ``(r, y)`` to ``u`` (observer state
    w): continuous, or with ``sample_period`` (s) the digital one, its observer discretised by a
    zero-order hold (``w⁺ = Φ w + Γ_y y + Γ_u u``, as `jflex._sampling.zoh_observer`)."""
    import control

    dt = [] if sample_period is None else [float(sample_period)]
    return control.ss(*_controller_matrices(design, model, sample_period), *dt, inputs=["r", "y"], outputs=["u"])


def _loop_matrices(design, model=None, observer: bool = True) -> StateMatrices:
    """The loop broken at the plant input (see `loop_transfer`)."""
    A, B, K, L, F, G, H = _matrices(design, model)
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


def _grid(A) -> np.ndarray:
    """A log grid, densified around every lightly damped pole, never on an undamped one (the
    open-loop plant has poles on the imaginary axis: there the response is infinite)."""
    w = np.logspace(-3, 5, 40001)
    eig = np.linalg.eigvals(A)
    for lam in eig:
        if lam.imag > 0 and abs(lam.real) < 0.2 * abs(lam):   # a resonance: resolve its peak
            half = max(50 * abs(lam.real), 1e-4 * abs(lam))
            w = np.concatenate([w, np.linspace(lam.imag - half, lam.imag + half, 4000)])
    w = np.unique(w[w > 0])
    axis = np.abs(eig[np.abs(eig.real) <= 1e-12 * np.maximum(np.abs(eig), 1.0)].imag)
    if axis.size:
        w = w[np.min(np.abs(w[:, None] - axis[None, :]), axis=1) > 1e-9 * np.maximum(w, 1.0)]
    return w


def _response(sys, w, chunk: int = 4096):
    """L(jω) of a SISO state space, by solves (exact at any ω), ``chunk`` frequencies at a time
    (the batch of complex matrices then stays in cache: 6× faster on 48,001 points than one
    batch, the same numbers)."""
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    w = np.atleast_1d(w)
    out = np.empty(w.size, dtype=complex)
    for i in range(0, w.size, chunk):
        part = w[i:i + chunk]
        x = np.linalg.solve(1j * part[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (part.size, n, 1)))
        out[i:i + chunk] = (C @ x)[:, 0, 0] + D[0, 0]
    return out


def _response_on_grid(sys, w):
    """L(jω) on many frequencies through the modal form (O(n) a point); by solves when the
    eigenvectors are too ill-conditioned for it. Crossovers are refined with `_response`."""
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) > 1e8:
        return _response(sys, w)
    r = (C @ V)[0] * np.linalg.solve(V, B)[:, 0]            # residues
    return (r[None, :] / (1j * w[:, None] - lam[None, :])).sum(axis=1) + D[0, 0]


def stability_margins(sys) -> dict:
    """``gain_margin_db``, ``phase_margin_deg``, ``delay_margin_s``, ``disk_margin`` and the
    frequencies (rad/s) of a SISO loop transfer ``sys`` (see the module docstring)."""
    w = _grid(np.asarray(sys.A))
    Lw = _response_on_grid(sys, w)

    def refine(f, idx):
        return np.array([scipy.optimize.brentq(f, w[i], w[i + 1], xtol=1e-14, rtol=1e-14) for i in idx])

    def mod(x):
        return abs(_response(sys, x)[0]) - 1.0

    def arg(x):
        return np.angle(-_response(sys, x)[0])

    a = np.angle(-Lw)
    idx = np.where((np.diff(np.sign(a)) != 0) & (np.abs(np.diff(a)) < np.pi))[0]
    idx = idx[np.real(Lw[idx]) <= 0]
    w180 = refine(arg, idx)
    wc = refine(mod, np.where(np.diff(np.sign(np.abs(Lw) - 1.0)) != 0)[0])
    gm = 1.0 / np.abs(_response(sys, w180)) if w180.size else np.array([])
    pm = np.remainder(np.angle(_response(sys, wc), deg=True), 360.0) - 180.0 if wc.size else np.array([])
    out = {"gain_margin_db": float("inf"), "phase_crossover_rad_s": None,
           "phase_margin_deg": float("inf"), "crossover_rad_s": None, "delay_margin_s": float("inf")}
    if gm.size and not np.all(np.isinf(gm)):
        i = int(np.argmin(np.abs(np.log(gm))))
        out.update(gain_margin_db=float(20 * np.log10(gm[i])), phase_crossover_rad_s=float(w180[i]))
    if pm.size:
        i = int(np.argmin(np.abs(pm)))
        out.update(phase_margin_deg=float(pm[i]), crossover_rad_s=float(wc[i]))
        delays = np.radians(pm) / wc
        out["delay_margin_s"] = float(np.min(np.where(delays > 0, delays, np.inf))) if np.any(pm > 0) else 0.0
    out["disk_margin"] = _disk_margin(sys, w, Lw)
    return out


def _disk_margin(sys, w, Lw) -> float:
    """``1 / max_ω |S − ½|``, the grid's maximum refined by a bounded search around it."""
    dev = np.abs(1.0 / (1.0 + Lw) - 0.5)
    i = int(np.argmax(dev))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    res = scipy.optimize.minimize_scalar(lambda x: -abs(1.0 / (1.0 + _response(sys, x)[0]) - 0.5),
                                         bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * hi})
    return float(1.0 / max(dev[i], -res.fun))


def margins(design, model=None) -> dict:
    """``{"observer": …, "state_feedback": …}``, each `stability_margins` of its loop."""
    # on the matrices themselves: python-control's import alone costs about 1.4 s of a CLI run
    return {"observer": stability_margins(_loop_matrices(design, model, observer=True)),
            "state_feedback": stability_margins(_loop_matrices(design, model, observer=False))}
