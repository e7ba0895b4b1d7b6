"""Every crossover of a SISO loop, continuous or discrete, found as the zeros of a rational function.

The phase crossovers of a loop L are the frequencies where L is real: the zeros on the imaginary
axis (continuous) or on the unit circle (discrete) of ``L − L~``, where ``L~(s) = L(−s)`` and
``L~(z) = L(1/z)`` is the para-conjugate, real-coefficient ``L`` being equal to its conjugate there.
The gain crossovers are the zeros of ``L L~ − 1``; the stationary points of the distance to −1 are
the zeros of the derivative of ``(1 + L)(1 + L~)``. Each function is built as a descriptor system
(``z E x = A x + B u``, ``y = C x + D u``: sums, products, para-conjugates and derivatives need no
inversion) and its zeros are the finite generalised eigenvalues of its Rosenbrock pencil
``([[A, B], [C, D]], [[E, 0], [0, 0]])``. Every candidate near the axis (or circle) is then
polished on the loop's own response, evaluated by direct solves, and kept only when the polished
point is a crossing there: the pencil proposes, the response decides.

The conventions are python-control's (`control.stability_margins`): a phase crossover at ω = 0
counts when L(0) is finite and real ≤ 0, the ends ω → ∞ and the Nyquist frequency π/T do not; a
continuous loop's stability margins are the local minima of |1 + L| at ω > 0, a discrete loop's
the smallest over [0, π/T].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.optimize


class Loop(NamedTuple):
    """A SISO loop ``(A, B, C, D)`` (NumPy, float) and its sample period ``dt`` (0: continuous)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float


class Crossings(NamedTuple):
    """All crossovers, ascending, and the margins at them (python-control's ``returnall``)."""

    gm: np.ndarray      # gain margins (ratios) at the phase crossovers
    pm: np.ndarray      # phase margins (degrees) at the gain crossovers
    sm: np.ndarray      # stability margins |1 + L| at the stationary points
    wpc: np.ndarray     # phase crossover frequencies (rad/s)
    wgc: np.ndarray     # gain crossover frequencies (rad/s)
    wms: np.ndarray     # stability margin frequencies (rad/s)


def as_loop(A, B, C, D, dt=0.0) -> Loop:
    """The four matrices checked for one input and one output; ``dt`` None or True as 0 / 1."""
    A = np.asarray(A, dtype=float)
    A = A.reshape(0, 0) if A.size == 0 else np.atleast_2d(A)
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    C = np.asarray(C, dtype=float).reshape(-1, n)
    D = np.atleast_2d(np.asarray(D, dtype=float))
    if A.shape != (n, n) or B.shape[1] != 1 or C.shape[0] != 1 or D.shape != (1, 1):
        raise ValueError(f"a loop must be SISO: A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}")
    dt = 0.0 if dt in (None, False) else (1.0 if dt is True else float(dt))
    return Loop(A, B, C, D, dt)


def response(loop: Loop, w, chunk: int = 4096) -> np.ndarray:
    """``L(jω)`` or ``L(e^{jωT})`` at the frequencies ``w`` (rad/s), by one solve per point."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    s = np.exp(1j * w * loop.dt) if loop.dt else 1j * w
    n = loop.A.shape[0]
    if n == 0:
        return np.full(w.shape, loop.D[0, 0], dtype=complex)
    out = np.empty(w.size, dtype=complex)
    for i in range(0, w.size, chunk):          # a chunk of complex matrices stays in cache
        with np.errstate(all="ignore"):
            M = s[i:i + chunk, None, None] * np.eye(n) - loop.A
            try:
                x = np.linalg.solve(M, np.broadcast_to(loop.B, (M.shape[0], n, 1)))
                out[i:i + chunk] = (loop.C @ x)[:, 0, 0] + loop.D[0, 0]
            except np.linalg.LinAlgError:      # a point on a pole: one at a time
                out[i:i + chunk] = [_point(loop, M_i) for M_i in M]
    return out


def _point(loop, M):
    try:
        return (loop.C @ np.linalg.solve(M, loop.B))[0, 0] + loop.D[0, 0]
    except np.linalg.LinAlgError:
        return complex(np.inf, np.nan)


# --- descriptor algebra: (E, A, B, C, D), one input and one output --------------------------------

def _descriptor(loop):
    n = loop.A.shape[0]
    return np.eye(n), loop.A, loop.B, loop.C, loop.D


def _para(G, discrete):
    """``G(−s)`` (continuous) or ``G(1/z)`` (discrete: states ζ = (E − zA)⁻¹Bu and η = zζ)."""
    E, A, B, C, D = G
    if not discrete:
        return E, -A, B, -C, D
    n = A.shape[0]
    Z, I = np.zeros((n, n)), np.eye(n)
    return (np.block([[I, Z], [Z, Z]]), np.block([[Z, I], [E, -A]]),
            np.vstack([np.zeros_like(B), -B]), np.hstack([np.zeros_like(C), C]), D)


def _sum(G1, G2):
    return (scipy.linalg.block_diag(G1[0], G2[0]), scipy.linalg.block_diag(G1[1], G2[1]),
            np.vstack([G1[2], G2[2]]), np.hstack([G1[3], G2[3]]), G1[4] + G2[4])


def _product(G1, G2):
    """``G1 · G2`` (G2 applied first)."""
    E1, A1, B1, C1, D1 = G1
    E2, A2, B2, C2, D2 = G2
    Z = np.zeros((A2.shape[0], A1.shape[0]))
    return (scipy.linalg.block_diag(E1, E2), np.block([[A1, B1 @ C2], [Z, A2]]),
            np.vstack([B1 @ D2, B2]), np.hstack([C1, D1 @ C2]), D1 @ D2)


def _scaled_plus(G, a, b):
    """``a G + b``."""
    E, A, B, C, D = G
    return E, A, B, a * C, a * D + b


def _derivative(G):
    """``G′ = −C X E X B`` with ``X = (zE − A)⁻¹``."""
    E, A, B, C, D = G
    n = A.shape[0]
    Z = np.zeros((n, n))
    return (np.block([[E, Z], [Z, E]]), np.block([[A, E], [Z, A]]),
            np.vstack([np.zeros_like(B), B]), np.hstack([-C, np.zeros_like(C)]), np.zeros((1, 1)))


def _zeros(G) -> np.ndarray:
    """The finite zeros of a SISO descriptor system (generalised eigenvalues of its pencil)."""
    E, A, B, C, D = G
    n = A.shape[0]
    M = np.block([[A, B], [C, D]])
    N = scipy.linalg.block_diag(E, np.zeros((1, 1)))
    if n == 0:
        return np.array([], dtype=complex)
    alpha, beta = scipy.linalg.eig(M, N, right=False, homogeneous_eigvals=True)
    scale = np.abs(M).max() + np.abs(N).max()
    # infinite (β ≈ 0) and indeterminate (α ≈ β ≈ 0, a singular pencil) eigenvalues are no zeros
    finite = np.abs(beta) > 1e-12 * np.abs(alpha)
    determinate = np.maximum(np.abs(alpha), np.abs(beta)) > 1e-13 * scale
    keep = finite & determinate
    return alpha[keep] / beta[keep]


def _on_boundary(z, dt) -> np.ndarray:
    """Frequencies (rad/s, ascending, in [0, ∞) or [0, π/T]) of the zeros near the imaginary axis
    or the unit circle: the pencil's candidates, accurate to its conditioning."""
    if dt:
        near = np.abs(np.abs(z) - 1.0) < 1e-5
        w = np.abs(np.angle(z[near])) / dt
    else:
        near = np.abs(z.real) < 1e-5 * np.maximum(np.abs(z), 1.0)
        w = np.abs(z[near].imag)
    return np.unique(w)


def _polish(f, w, lo=0.0, hi=np.inf):
    """A root of the real function ``f`` near the candidate ``w``: Brent's method on the first
    bracket around it that changes sign with ``f`` finite throughout; None when none does (no
    crossing there, or a pole of L where the sign changes)."""
    f0 = f(w)
    if f0 == 0.0:
        return w
    for delta in (1e-9, 1e-7, 1e-5, 1e-3):
        a, b = max(lo, w * (1 - delta) - delta), min(hi, w * (1 + delta) + delta)
        fa, fb = f(a), f(b)
        if not (np.isfinite(fa) and np.isfinite(fb)):
            continue
        for x, y, fx, fy in ((a, w, fa, f0), (w, b, f0, fb)):
            if np.isfinite(fx) and np.isfinite(fy) and fx * fy < 0:
                try:
                    return scipy.optimize.brentq(f, x, y, xtol=1e-15, rtol=4 * np.finfo(float).eps)
                except ValueError:      # f is not finite inside: a pole of L, not a crossing
                    continue
    return None


def _merged(w, rel=1e-9) -> np.ndarray:
    w = np.sort(np.asarray([x for x in w if x is not None], dtype=float))
    keep = [x for i, x in enumerate(w) if i == 0 or x - w[i - 1] > rel * max(abs(x), 1e-12)]
    return np.asarray(keep, dtype=float)


def phase_crossovers(loop: Loop) -> np.ndarray:
    """Frequencies where L is real and ≤ 0 (ω = 0 included when L(0) is finite)."""
    G = _descriptor(loop)
    nyq = np.pi / loop.dt if loop.dt else np.inf
    cand = _on_boundary(_zeros(_sum(G, _scaled_plus(_para(G, bool(loop.dt)), -1.0, 0.0))), loop.dt)

    def f(x):
        L = response(loop, x)[0]
        return L.imag / abs(L) if abs(L) > 0 else 0.0

    found = [0.0] + [_polish(f, w, 0.0, nyq) if w > 0 else 0.0 for w in cand]
    w = _merged([x for x in found if x is not None and x < nyq * (1 - 1e-12)])
    L = response(loop, w) if w.size else np.array([], dtype=complex)
    keep = np.isfinite(L) & (L.real <= 0) & (np.abs(L.imag) <= 1e-8 * np.maximum(np.abs(L), 1e-300))
    return w[keep]


def gain_crossovers(loop: Loop) -> np.ndarray:
    """Frequencies ω > 0 where |L| = 1."""
    G = _descriptor(loop)
    nyq = np.pi / loop.dt if loop.dt else np.inf
    cand = _on_boundary(_zeros(_scaled_plus(_product(G, _para(G, bool(loop.dt))), 1.0, -1.0)), loop.dt)

    def f(x):
        return np.log(abs(response(loop, x)[0]))

    w = _merged([_polish(f, w, 0.0, nyq) for w in cand if 0 < w < nyq])
    return w[(w > 0) & (w < nyq)]


def stationary_minima(loop: Loop) -> np.ndarray:
    """Frequencies of the local minima of |1 + L(jω)| at ω > 0 (continuous), or of its smallest
    value over [0, π/T] (discrete), as python-control defines the stability margin."""
    G = _descriptor(loop)
    one_plus = _scaled_plus(G, 1.0, 1.0)
    F = _product(one_plus, _para(one_plus, bool(loop.dt)))
    cand = _on_boundary(_zeros(_derivative(F)), loop.dt)

    def dist(x):
        return abs(1.0 + response(loop, x)[0])

    nyq = np.pi / loop.dt if loop.dt else np.inf
    minima = []
    for w in cand:
        if not 0 < w < nyq:
            continue
        h = 1e-4 * max(w, 1e-6)
        res = scipy.optimize.minimize_scalar(dist, bounds=(max(w - h, 0.0), min(w + h, nyq)), method="bounded",
                                             options={"xatol": 1e-13 * max(w, 1e-6)})
        x = float(res.x)
        if dist(x) <= min(dist(x * (1 - 1e-6)), dist(x * (1 + 1e-6))):
            minima.append(x)
    w = _merged(minima)
    if not loop.dt:
        return w
    ends = [x for x in (0.0, nyq) if np.isfinite(dist(x))]
    allw = np.concatenate([w, ends])
    return allw[[int(np.argmin([dist(x) for x in allw]))]] if allw.size else allw


def crossings(loop: Loop) -> Crossings:
    """Every phase and gain crossover and stability-margin point, with the margins there."""
    wpc, wgc, wms = phase_crossovers(loop), gain_crossovers(loop), stationary_minima(loop)
    Lp, Lg, Ls = (response(loop, w) if w.size else np.array([], dtype=complex) for w in (wpc, wgc, wms))
    with np.errstate(divide="ignore"):
        gm = 1.0 / np.abs(Lp)
    pm = np.remainder(np.angle(Lg, deg=True), 360.0) - 180.0
    return Crossings(gm, pm, np.abs(1.0 + Ls), wpc, wgc, wms)


def closed_loop_poles(loop: Loop) -> np.ndarray:
    """The poles of ``L / (1 + L)`` (negative unity feedback): eigenvalues of ``A − B(1 + D)⁻¹C``;
    infinite (NaN) when ``1 + D = 0``."""
    d = 1.0 + loop.D[0, 0]
    if d == 0:
        return np.full(max(loop.A.shape[0], 1), np.nan + 0j)
    return np.linalg.eigvals(loop.A - loop.B @ loop.C / d) if loop.A.size else np.array([], dtype=complex)


def closed_loop_stable(loop: Loop) -> bool:
    """Every closed-loop pole in the open left half-plane (continuous) or the open unit disc."""
    p = closed_loop_poles(loop)
    if not np.all(np.isfinite(p)):
        return False
    return bool(np.all(np.abs(p) < 1.0)) if loop.dt else bool(np.all(p.real < 0))


def select(c: Crossings) -> tuple:
    """python-control's single values: the gain margin nearest 1 (in log), the phase margin
    smallest in size, the smallest stability margin, and their frequencies (inf/NaN when none)."""
    gm, wpc = float("inf"), float("nan")
    if c.gm.size and not np.all(np.isinf(c.gm)):
        with np.errstate(divide="ignore"):
            i = int(np.argmin(np.abs(np.log(c.gm))))
        gm, wpc = float(c.gm[i]), float(c.wpc[i])
    pm, wgc = float("inf"), float("nan")
    if c.pm.size:
        i = int(np.argmin(np.abs(c.pm)))
        pm, wgc = float(c.pm[i]), float(c.wgc[i])
    sm, wms = float("inf"), float("nan")
    if c.sm.size:
        i = int(np.argmin(c.sm))
        sm, wms = float(c.sm[i]), float(c.wms[i])
    return gm, pm, sm, wpc, wgc, wms


def unwrapped_phase_deg(loop: Loop, w) -> np.ndarray:
    """The phase of a continuous loop ``L(jω)`` (degrees), continuous in ω as the Nyquist contour
    has it: the sum of each zero's and pole's angle, ``Σ arg(jω − z) − Σ arg(jω − p)``, plus the
    gain's; across a pole on the axis it drops by 180° (the contour passes it on the right). The
    turn is chosen so the lowest frequency's phase lies in (−360°, 0°].
    A grid cannot do this by unwrapping: a lightly damped pair turns the phase by 180° within
    one grid step, and an undamped one jumps."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    poles = np.linalg.eigvals(loop.A) if loop.A.size else np.array([], dtype=complex)
    zeros = _zeros(_descriptor(loop))
    s = 1j * w[:, None]
    factors = (np.angle(s - zeros[None, :]).sum(axis=1) if zeros.size else 0.0) \
        - (np.angle(s - poles[None, :]).sum(axis=1) if poles.size else 0.0)
    L = response(loop, w)
    ok = np.isfinite(L) & (np.abs(L) > 0)
    base = np.where(ok, np.angle(L), np.nan)
    offset = np.nanmedian(np.remainder(base - factors + np.pi, 2 * np.pi) - np.pi)   # the gain's angle
    phase = factors + offset
    # on the branch of the response itself where it is finite (rounding never moves it a turn)
    phase = np.where(ok, base + 2 * np.pi * np.round((phase - base) / (2 * np.pi)), phase)
    phase = np.degrees(phase)
    return phase - 360.0 * np.ceil(phase[0] / 360.0)       # the first point in (−360°, 0°]
