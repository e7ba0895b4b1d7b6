"""What an identification reports: the fitted values with their uncertainty, the fit per record and
output, the identified plant's modes, and the warnings for values the data does not determine."""

from __future__ import annotations

import numpy as np

import jflex

from ._fit_keys import plant_at
from ._identify import Fit, Problem

Z95 = 1.959963984540054


def parameters(fits, fit: Fit) -> dict:
    """``{KEY: {value, std, ci95, start}}``: std by the delta method on the log value, the 95 %
    interval ``exp(log v ± 1.96 σ_log)`` (the fit's own, asymmetric, always positive)."""
    s = np.sqrt(np.maximum(np.diag(fit.cov), 0.0))
    out = {}
    for j, f in enumerate(fits):
        v = float(np.exp(fit.theta[j]))
        out[f.key] = {"value": v, "std": v * float(s[j]),
                      "ci95": [float(np.exp(fit.theta[j] - Z95 * s[j])), float(np.exp(fit.theta[j] + Z95 * s[j]))],
                      "start": f.start}
    return out


def value_covariance(fit: Fit) -> tuple[np.ndarray, np.ndarray]:
    """The covariance of the values (not their logarithms) and the correlation matrix."""
    v = np.exp(fit.theta)
    cov = fit.cov * np.outer(v, v)
    s = np.sqrt(np.maximum(np.diag(fit.cov), 1e-300))
    return cov, fit.cov / np.outer(s, s)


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
    carried by central differences in the log values)."""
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
    k = base.size // 2
    return {"omega_n": base[:k].tolist(), "omega_n_std": std[:k].tolist(),
            "zeta": base[k:].tolist(), "zeta_std": std[k:].tolist()}


def undetermined(params: dict, correlation: np.ndarray, keys: list[str]) -> list[str]:
    """One line per value the data does not determine: a 95 % interval wider than ±50 % of the
    value, or a correlation above 0.99 with another."""
    lines = []
    for j, k in enumerate(keys):
        p = params[k]
        lo, hi = p["ci95"]
        if hi > 1.5 * p["value"] or lo < 0.5 * p["value"]:
            lines.append(f"{k} is not determined by the data: its 95 % interval {lo:.4g} … {hi:.4g} is wider "
                         f"than ±50 % of {p['value']:.4g}")
        others = [i for i in range(len(keys)) if i != j and abs(correlation[j, i]) > 0.99]
        if others:
            lines.append(f"{k} is not determined by the data apart from {keys[others[0]]}: they correlate at "
                         f"{correlation[j, others[0]]:+.4f}")
    return lines
