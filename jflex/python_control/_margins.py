"""``stability_margins``, ``margin`` and ``disk_margins`` with python-control's signatures and
conventions, on `jflex.synthesis._loop_margins` (crossovers as zeros of rational functions, polished on the
loop's response)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.optimize
from control import FRD, StateSpace, TransferFunction, ss
from control.exception import ControlMIMONotImplemented
from control.margins import stability_margins as _control_stability_margins   # (before any substitution)

from ..synthesis._loop_margins import Crossings, as_loop, closed_loop_stable, crossings, response, select

_SYSDATA = "Margin sysdata must be either a linear system or a 3-sequence of mag, phase, omega."


def _system(sysdata):
    """An FRD (smoothly interpolated, as python-control takes it) or a StateSpace."""
    if isinstance(sysdata, FRD):
        sys = FRD(sysdata, smooth=True)
    elif isinstance(sysdata, (StateSpace, TransferFunction)):
        sys = sysdata
    elif getattr(sysdata, "__iter__", False) and len(sysdata) == 3:
        try:
            mag, phase, omega = (np.asarray(v, dtype=float) for v in sysdata)
            sys = FRD(mag * np.exp(1j * phase * math.pi / 180.0), omega, smooth=True)
        except (TypeError, ValueError):
            raise ValueError(_SYSDATA) from None
    else:
        raise ValueError(_SYSDATA)
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ControlMIMONotImplemented("Can only do margins for SISO system")
    return sys


def _without_states(sysdata) -> bool:
    """A loop that has no state-space realisation of its own here: a number (a static gain), a
    transfer function without dynamics (a constant, or zero) or an improper one. python-control
    computes their margins on its polynomials, and so they are its own answer."""
    if isinstance(sysdata, (int, float, complex, np.number)) and not isinstance(sysdata, bool):
        return True
    if isinstance(sysdata, TransferFunction) and sysdata.ninputs == 1 and sysdata.noutputs == 1:
        num, den = np.trim_zeros(np.atleast_1d(sysdata.num[0][0]), "f"), np.trim_zeros(np.atleast_1d(sysdata.den[0][0]), "f")
        return num.size <= 1 and den.size <= 1 or num.size > den.size or not np.any(num)
    if isinstance(sysdata, StateSpace):
        return sysdata.nstates == 0
    return False


def _loop(sys):
    S = sys if isinstance(sys, StateSpace) else ss(sys)
    return as_loop(S.A, S.B, S.C, S.D, S.dt)


def _likely_inaccurate_poly(sys) -> bool:
    """python-control's test for when its polynomial method is likely inaccurate on a discrete
    loop (``num(z)num(1/z) ≪ den(z)den(1/z)``), on which it falls back to its 'frd' method."""
    from control import tf

    T = tf(sys)
    num, den = T.num[0][0], T.den[0][0]
    p1, p2 = np.polymul(num, num[::-1]), np.polymul(den, den[::-1])
    if len(num) < len(den):
        p1 = np.polymul(p1, [1] + [0] * (len(den) - len(num)))
    return bool(np.linalg.norm(p1) < 1e-4 * np.linalg.norm(p2))


def _grid_crossings(f_resp, w) -> Crossings:
    """Crossovers found by sign changes of the response on the grid ``w`` and refined by Brent's
    method on ``f_resp`` (python-control's 'frd' method; for an LTI loop ``f_resp`` is its exact
    response, for measured data the interpolated one)."""

    def arg(x):
        return np.angle(-f_resp(np.atleast_1d(x)))[0]

    def mod(x):
        return np.abs(f_resp(np.atleast_1d(x)))[0] - 1.0

    def dstab(x):
        return np.abs(f_resp(np.atleast_1d(x)) + 1.0)[0]

    Lw = f_resp(w)
    idx = np.where(np.diff(np.sign(np.angle(-Lw))))[0]
    idx = idx[np.real(Lw[idx]) <= 0]
    wpc = np.array([scipy.optimize.brentq(arg, w[i], w[i + 1]) for i in idx])
    idx = np.where(np.diff(np.sign(np.abs(Lw) - 1.0)))[0]
    wgc = np.array([scipy.optimize.brentq(mod, w[i], w[i + 1]) for i in idx])
    d = np.abs(Lw + 1.0)
    idx, = np.where(np.diff(np.sign(np.diff(d))) > 0)
    wms = np.array([scipy.optimize.minimize_scalar(dstab, bracket=(w[i], w[i + 1])).x for i in idx])
    wms = wms[(wms >= w[0]) & (wms <= w[-1])]
    Lp, Lg, Ls = (f_resp(x) if x.size else np.array([], dtype=complex) for x in (wpc, wgc, wms))
    with np.errstate(divide="ignore"):
        gm = 1.0 / np.abs(Lp)
    return Crossings(gm, np.remainder(np.angle(Lg, deg=True), 360.0) - 180.0, np.abs(Ls + 1.0), wpc, wgc, wms)


def _lti_grid(sys):
    from control.freqplot import _default_frequency_range

    w = _default_frequency_range(sys)
    return w[w < np.pi / sys.dt] if sys.isdtime(strict=True) else w


def _above(c: Crossings, epsw: float, discrete: bool) -> Crossings:
    """python-control's ``epsw``: phase crossovers at ω ≥ epsw, the others at ω > epsw (a
    discrete loop's stability margin, the smallest over [0, π/T], is not filtered)."""
    p, g, s = c.wpc >= epsw, c.wgc > epsw, (c.wms > epsw) | discrete
    return Crossings(c.gm[p], c.pm[g], c.sm[s], c.wpc[p], c.wgc[g], c.wms[s])


def stability_margins(sysdata, returnall=False, epsw=0.0, method="best"):
    """Stability margins and crossover frequencies of a SISO loop, as `control.stability_margins`:
    ``gm, pm, sm, wpc, wgc, wms`` (gain margin as a ratio, phase margin in degrees, stability
    margin min |1 + L|, frequencies in rad/s), every one found with ``returnall=True``.

    ``sysdata`` is a StateSpace or TransferFunction (continuous or discrete), an FRD, or
    ``(mag, phase_deg, omega)``. For an LTI loop the 'poly' and 'best' methods find every
    crossover as a zero of a rational function (`jflex.synthesis._loop_margins`) and polish it on the
    response; 'frd' (and 'best' where python-control would fall back to it on a discrete loop,
    with its warning) searches python-control's default frequency grid and polishes on the exact
    response. Measured data are interpolated as python-control interpolates them. Not
    differentiable: the crossovers are found in NumPy. `closed_loop` says whether the loop is
    stable in negative unity feedback (a margin of an unstable loop does not hold).
    """
    if method not in ("best", "poly", "frd"):
        raise ValueError("method " + str(method) + " unknown")
    if _without_states(sysdata):
        return _control_stability_margins(sysdata, returnall=returnall, epsw=epsw, method=method)
    sys = _system(sysdata)
    if isinstance(sys, FRD):
        w = np.asarray(sys.omega, dtype=float)
        c = _grid_crossings(lambda x: sys(1j * x) if sys.isctime() else sys(np.exp(1j * x * sys.dt)), w)
    else:
        loop = _loop(sys)
        frd = method == "frd"
        if method == "best" and loop.dt and _likely_inaccurate_poly(sys):
            warnings.warn("stability_margins: Falling back to 'frd' method because of chance of numerical "
                          "inaccuracy in 'poly' method.", stacklevel=2)
            frd = True
        c = _grid_crossings(lambda x: response(loop, x), _lti_grid(sys)) if frd else crossings(loop)
    c = _above(c, epsw, bool(sys.isdtime(strict=True)))
    return tuple(c) if returnall else select(c)


def closed_loop(sysdata) -> bool:
    """Whether the LTI loop ``sysdata`` is stable in negative unity feedback."""
    return closed_loop_stable(_loop(_system(sysdata)))


def margin(*args):
    """Gain and phase margins, as `control.margin`: ``gm, pm, wcg, wcp = margin(sys)`` or
    ``margin(mag, phase_deg, omega)`` (see `stability_margins`)."""
    if len(args) == 1:
        m = stability_margins(args[0])
    elif len(args) == 3:
        m = stability_margins(args)
    else:
        raise ValueError("Margin needs 1 or 3 arguments; received %i." % len(args))
    return m[0], m[1], m[3], m[4]


def disk_margins(L, omega, skew=0.0, returnall=False):
    """Disk margins of a SISO loop at the frequencies ``omega``, as `control.disk_margins`:
    ``DM, DGM, DPM`` (disk margin, its gain margin in dB and phase margin in degrees), the
    smallest over ``omega`` or (``returnall``) at each. ``skew`` 0 is the balanced disk, 1 the
    sensitivity S, −1 the complementary sensitivity T. MIMO loops raise
    ControlMIMONotImplemented (python-control needs slycot's μ bound for them)."""
    if not isinstance(L, (StateSpace, TransferFunction)):
        raise ValueError("Loop gain must be state-space or transfer function object")
    if L.ninputs != L.noutputs:
        raise ValueError("Loop gain must be square (n_inputs = n_outputs)")
    if L.ninputs != 1:
        raise ControlMIMONotImplemented("Need slycot to compute MIMO disk_margins (jflex computes SISO disk "
                                        "margins only)")
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if not np.all(np.isfinite(omega)):
        raise ValueError(f"omega holds {int(np.sum(~np.isfinite(omega)))} frequencies that are not finite (NaN or "
                         f"inf): give finite frequencies in rad/s")
    with np.errstate(all="ignore"):
        DM = 1.0 / np.abs(1.0 / (1.0 + response(_loop(L), omega)) + 0.5 * (skew - 1.0))
        gmin = (1 - 0.5 * DM * (1 - skew)) / (1 + 0.5 * DM * (1 + skew))
        gmax = (1 + 0.5 * DM * (1 - skew)) / (1 - 0.5 * DM * (1 + skew))
        DGM = 20 * np.log10(np.minimum(1 / gmin, gmax))
        DGM = np.where(np.isnan(DGM), np.inf, DGM)
        cosp = (1 + gmin * gmax) / (gmin + gmax)
        DPM = np.where(np.isinf(gmax), 90.0, np.where(np.abs(cosp) >= 1.0, np.inf,
                                                     np.degrees(np.arccos(np.clip(cosp, -1, 1)))))
    if returnall:
        return DM, DGM, DPM
    gm = DGM[np.argmin(DGM)] if DGM.size and not np.all(np.isinf(DGM)) else float("inf")
    return (float("inf") if DM.size == 0 else np.min(DM), gm,
            float("inf") if DPM.size == 0 else DPM[np.argmin(DPM)])
