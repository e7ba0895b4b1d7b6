"""The frequency-domain start of an identification: the plant's stiffnesses set so that its modes
fall on the resonances of the records.

A structural mode that starts 8 % off makes a plain output-error fit slip by cycles within a
second, a local minimum it cannot leave. The records' frequency responses (Welch estimates
``S_uy / S_uu`` from the recorded force to each output: the plant's own response, in open or
closed loop, since ``u`` is the force applied) peak at the modes whatever the rest of the model.
Each mode of the starting model finds its peak within a factor 4/3 (parabolic interpolation on
the log magnitude), where the estimate's resolution is fine enough, and Gauss–Newton on
``log ω_i`` moves the fitted stiffnesses until the model's modes sit on them.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import csd, welch

import jflex

from ._fit_keys import plant_at

SEARCH = 4.0 / 3.0       # a mode looks for its peak within ω/SEARCH … ω·SEARCH
RESOLUTION = 4           # a mode needs at least this many frequency bins below it
DIP = 0.1                # a bin where the force has under this share of its median power is left out


def _response(record, name: str):
    """``(ω (rad/s), |S_uy / S_uu|, S_uu)`` of output ``name``."""
    fs = 1.0 / record.sample_period
    n = int(2 ** int(np.floor(np.log2(max(16, record.u.size)))))
    f, Puu = welch(record.u, fs, nperseg=n)
    _, Puy = csd(record.u, record.outputs[name], fs, nperseg=n)
    return 2 * np.pi * f, np.abs(Puy) / np.maximum(Puu, 1e-300), Puu


def _peak(w, G, near: float, Puu):
    """The peak of ``G`` within ``near/SEARCH … near·SEARCH`` (rad/s), None where there is none.
    Bins where the force has under `DIP` of its median power there are left out: the estimate
    of a finite record has deep dips, and dividing by one makes a peak of the noise."""
    sel = np.nonzero((w > near / SEARCH) & (w < near * SEARCH))[0]
    if sel.size:
        sel = sel[Puu[sel] >= DIP * np.median(Puu[sel])]
    if sel.size < 3 or w[1] * RESOLUTION > near:
        return None
    i = sel[np.argmax(G[sel])]
    if i in (sel[0], sel[-1]):
        return None                       # no peak inside the window: an edge of a slope
    if not np.all(np.isin([i - 1, i + 1], sel)):
        return w[i]                       # a neighbour left out: no interpolation through it
    a, b, c = np.log(G[i - 1:i + 2])
    shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
    return w[i] + shift * (w[1] - w[0])


def measured_modes(records, model_omegas) -> np.ndarray:
    """The peak near each model frequency (rad/s; NaN where none is found), the median over
    records and outputs."""
    found = []
    for r in records:
        for name in r.outputs:
            w, G, Puu = _response(r, name)
            found.append([_peak(w, G, om, Puu) or np.nan for om in model_omegas])
    arr = np.asarray(found, dtype=float)
    return np.array([np.nanmedian(col) if np.any(np.isfinite(col)) else np.nan for col in arr.T])


def _omegas(plant, fits, theta):
    p = plant_at(plant, fits, np.exp(theta))
    return jflex.oscillatory_modes(np.asarray(jflex.linearize(p).A))[0]


def frequency_start(plant, fits, records, theta0, iterations: int = 10):
    """``theta0`` with its stiffness entries moved so that the model's modes match the records'
    resonances; ``theta0`` itself where no stiffness is fitted or no resonance is found."""
    stiff = [j for j, f in enumerate(fits) if f.field == "joint_stiffness"]
    omegas = _omegas(plant, fits, theta0)
    target = measured_modes(records, omegas)
    use = np.isfinite(target)
    if not stiff or not np.any(use):
        return theta0
    theta = np.asarray(theta0, float).copy()
    for _ in range(iterations):
        om = _omegas(plant, fits, theta)
        if om.size != target.size:
            return theta0
        r = np.log(om[use]) - np.log(target[use])
        J = np.zeros((r.size, len(stiff)))
        for c, j in enumerate(stiff):
            d = theta.copy()
            d[j] += 1e-6
            J[:, c] = (np.log(_omegas(plant, fits, d)[use]) - np.log(om[use])) / 1e-6
        step = np.clip(np.linalg.lstsq(J, -r, rcond=None)[0], -0.5, 0.5)
        theta[stiff] += step
        if np.max(np.abs(step)) < 1e-9:
            break
    return theta
