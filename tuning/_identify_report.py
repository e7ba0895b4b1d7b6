"""What an identification reports: the fitted values with their uncertainty, the fit per record and
output, the identified plant's modes, and the warnings for values the data does not determine."""

from __future__ import annotations

import numpy as np

import jflex

from ._fit_keys import plant_at
from ._output_error import Fit, Problem

Z95 = 1.959963984540054


# a value is not determined when changing it by a factor e moves the whitened outputs by less
# than one noise std in all (its Jacobian column is zero or nearly so): its std is not reported
LEAST_INFORMATION = 1.0


def determined(fit: Fit) -> np.ndarray:
    """(P,) bool: the data determine each fitted value (`LEAST_INFORMATION`)."""
    return (np.isfinite(fit.information) & (fit.information >= LEAST_INFORMATION) & (np.diag(fit.cov) > 0)
            & ~fit.at_bound)


def parameters(fits, fit: Fit) -> dict:
    """``{KEY: {value, std, ci95, start}}``: std by the delta method on the log value, the 95 %
    interval ``exp(log v ± 1.96 σ_log)`` (the fit's own, asymmetric, always positive); std and
    interval None for a value the data do not determine."""
    s = np.sqrt(np.maximum(np.diag(fit.cov), 0.0))
    known = determined(fit)
    out = {}
    for j, f in enumerate(fits):
        v = float(np.exp(fit.theta[j]))
        out[f.key] = {"value": v, "std": v * float(s[j]) if known[j] else None,
                      "ci95": [float(np.exp(fit.theta[j] - Z95 * s[j])), float(np.exp(fit.theta[j] + Z95 * s[j]))]
                      if known[j] else None, "start": f.start}
    return out


def value_covariance(fit: Fit) -> tuple[list, list]:
    """The covariance of the values (not their logarithms) and the correlation matrix, as lists,
    with None in the rows and columns of a value the data do not determine."""
    v = np.exp(fit.theta)
    known = determined(fit)
    s = np.sqrt(np.maximum(np.diag(fit.cov), 1e-300))
    out = []
    for m in (fit.cov * np.outer(v, v), fit.cov / np.outer(s, s)):
        out.append([[float(m[i, j]) if known[i] and known[j] else None for j in range(v.size)] for i in range(v.size)])
    return out[0], out[1]


def simulated(prob: Problem, fit: Fit, record_index: int, record) -> dict:
    """The model's outputs over one whole record, simulated from its fitted initial state (one
    trajectory, not the segments)."""
    seg = prob.segments
    first = int(np.nonzero((seg.record == record_index) & seg.first)[0][0])
    plant = plant_at(prob.plant, list(prob.fits), np.exp(fit.theta))
    xs = np.asarray(jflex.forced_rollout_jit(plant, record.u, prob.period, x0=fit.X[first], substeps=prob.substeps))
    return {name: xs[:-1, int(idx)] for name, idx in zip(seg.outputs, seg.state_index) if name in record.outputs}


def fit_percent(y, yhat) -> float:
    """``100 (1 − ‖y − ŷ‖ / ‖y − mean y‖)``, as MATLAB's ``compare`` reports it."""
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / max(np.linalg.norm(y - np.mean(y)), 1e-300)))


def modes(prob: Problem, fit: Fit) -> dict:
    """``omega_n``, ``zeta`` of the identified open-loop plant and their std (the covariance
    carried by central differences in the log values; None where an undetermined value moves it)."""
    def at(theta):
        p = plant_at(prob.plant, list(prob.fits), np.exp(theta))
        return np.concatenate(jflex.oscillatory_modes(np.asarray(jflex.linearize(p).A)))

    base = at(fit.theta)
    J = np.zeros((base.size, fit.theta.size))
    for j in range(fit.theta.size):
        h = np.zeros_like(fit.theta)
        h[j] = 1e-6
        J[:, j] = (at(fit.theta + h) - at(fit.theta - h)) / 2e-6
    std = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", J, fit.cov, J), 0.0))
    # a mode that an undetermined value moves has no std either
    moved = np.any(np.abs(J[:, ~determined(fit)]) > 1e-9 * np.maximum(np.abs(base), 1e-300)[:, None], axis=1)
    std = [None if m else float(v) for v, m in zip(std, moved)]
    k = base.size // 2
    return {"omega_n": base[:k].tolist(), "omega_n_std": std[:k],
            "zeta": base[k:].tolist(), "zeta_std": std[k:]}


def undetermined(params: dict, correlation: list, keys: list[str], fits=(), fit: Fit | None = None) -> list[str]:
    """One line per value the data does not determine: one that ended on a bound, one with no
    information at all (std None), a 95 % interval wider than ±50 % of the value, or a
    correlation above 0.99 with another."""
    lines = []
    for j, k in enumerate(keys):
        p = params[k]
        if fit is not None and fit.at_bound[j]:
            f = fits[j]
            which = f"LOW {f.low:g}" if p["value"] <= np.sqrt(f.low * f.high) else f"HIGH {f.high:g}"
            lines.append(f"{k} ended on its bound {which}: the data pull it beyond, so its std is not determined "
                         f"there (reported as null)")
            continue
        if p["std"] is None:
            lines.append(f"{k} is not determined by the data: changing it by a factor e moves the fit by less "
                         f"than one noise std in all, so its std is not determined (reported as null)")
            continue
        lo, hi = p["ci95"]
        if hi > 1.5 * p["value"] or lo < 0.5 * p["value"]:
            lines.append(f"{k} is not determined by the data: its 95 % interval {lo:.4g} … {hi:.4g} (std "
                         f"{p['std']:.3g}) is wider than ±50 % of {p['value']:.4g}")
        others = [i for i in range(len(keys)) if i != j and correlation[j][i] is not None
                  and abs(correlation[j][i]) > 0.99]
        if others:
            lines.append(f"{k} is not determined by the data apart from {keys[others[0]]}: they correlate at "
                         f"{correlation[j][others[0]]:+.4f}")
    return lines
