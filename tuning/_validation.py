"""A model checked on records it was not fitted to, as MATLAB's ``compare`` and ``resid`` do.

Each record is simulated with the config's plant, driven by its recorded force held over each
sample, from its estimated initial state: at rest at the cart position that fits the record
best (``initial = "rest"``; the plant is the same anywhere on its track, so that position is
the mean offset of the measured x from the run that starts at 0), or from a state fitted to the
record (``"estimate"``, the identification's fit with no values free). Per record and output:
the fit percentage, and the residuals' autocorrelation and cross-correlation with the input
against the 99 % band of white noise (`tuning._residuals`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

import jflex

from ._output_error import Problem, identify
from ._identify_report import fit_percent
from ._residuals import correlations, share_outside
from ._segments import cut, initial_states, segment_length


class Validated(NamedTuple):
    """One record: the record, the model's outputs ``model`` {name: (T,)}, and the residual
    `tuning._residuals.Correlations` of each output."""

    record: jflex.Record
    model: dict
    correlations: dict


def _from_rest(plant, record, substeps: int) -> np.ndarray:
    x0 = np.zeros(2 * plant.n_dof)
    xs = np.asarray(jflex.forced_rollout_jit(plant, record.u, record.sample_period, x0=x0, substeps=substeps))
    x0[0] = float(np.mean(record.outputs["x"] - xs[:-1, 0]))
    return x0


def _estimated(plant, record, substeps: int) -> np.ndarray:
    seg = cut([record], plant.n_links, segment_length([record], 0.5))
    prob = Problem(plant, (), seg, record.sample_period, substeps, np.zeros((seg.u.shape[0], 2 * plant.n_dof)), True)
    fit = identify(prob, np.zeros(0), initial_states(seg, plant.n_dof, record.sample_period), noise={})
    return fit.X[0]


def validated(cfg: jflex.Config | dict, record, initial: str = "rest") -> Validated:
    """The config's plant on ``record`` (`jflex.Record`), from its estimated initial state."""
    plant = jflex.with_terms(jflex.plant_from_config(cfg))
    substeps = jflex.hold_substeps(record.sample_period, jflex.as_config(cfg).simulation.dt)
    x0 = (_from_rest if initial == "rest" else _estimated)(plant, record, substeps)
    xs = np.asarray(jflex.forced_rollout_jit(plant, record.u, record.sample_period, x0=x0, substeps=substeps))
    names = jflex.output_names(plant.n_links)
    model = {n: xs[:-1, names.index(n)] for n in record.outputs}
    return Validated(record, model, {n: correlations(record.outputs[n] - model[n], record.u, record.outputs[n]) for n in model})


def summary(v: Validated) -> dict:
    """The JSON of one record: ``fit_percent``, ``autocorrelation_outside`` and
    ``cross_correlation_outside`` (shares of the lags outside the 99 % band) and ``white`` (the
    residuals pass the whiteness test), each {output: …}, and ``samples``."""
    shares = {n: share_outside(c) for n, c in v.correlations.items()}
    return {"fit_percent": {n: fit_percent(v.record.outputs[n], m) for n, m in v.model.items()},
            "autocorrelation_outside": {n: s[0] for n, s in shares.items()},
            "cross_correlation_outside": {n: s[1] for n, s in shares.items()},
            "white": {n: c.white for n, c in v.correlations.items()}, "samples": int(v.record.time.size)}
