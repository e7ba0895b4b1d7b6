"""`identify_plant`: records and fitted keys in, the identification's results out (the library
face of ``jflex identify``)."""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

import jflex

from . import _identify_report as report
from ._fit_keys import FitKey, config_at, parse_fits, positive_number
from ._frequency_start import frequency_start
from ._identify import Fit, Problem, identify
from ._segments import cut, initial_states, segment_length

class Identification(NamedTuple):
    """``results`` (the JSON's fields), ``config`` (the fitted values in place), the ``fit``,
    the ``problem``, the ``records``, the ``fits`` and the per-record model outputs ``model``."""

    results: dict
    config: dict
    fit: Fit
    problem: Problem
    records: list
    fits: list
    model: list


def parse_noise(items, names) -> dict:
    """``--noise NAME=STD`` items as ``{name: std}`` (std > 0, m or rad)."""
    out = {}
    for item in items or ():
        name, _, text = item.replace(" ", "").partition("=")
        if name not in names:
            raise ValueError(f"--noise {item!r}: '{name}' is not a recorded output (one of {', '.join(names)})")
        v = positive_number(text, f"--noise {item!r} is malformed: expected NAME=STD, e.g. x=1e-5",
                            f"--noise {item!r}: STD must be a positive finite number")
        if name in out:
            raise ValueError(f"--noise {name} is given twice")
        out[name] = v
    return out


def _slowest_period(plant) -> float:
    wn = jflex.oscillatory_modes(np.asarray(jflex.linearize(plant).A))[0]
    return float(2 * np.pi / wn[0]) if wn.size else 0.0


def prepare(cfg: dict, records, fit_items, *, initial: str, segment: float, noise=()) -> tuple[Problem, list[FitKey], dict]:
    """The `Problem` of ``records``, the fitted keys and the given noise levels, every check on
    them done first (one line each)."""
    if isinstance(segment, bool) or not isinstance(segment, (int, float)) or not math.isfinite(segment) or segment < 0:
        raise ValueError(f"--segment {segment!r} is invalid: 0 (one segment a record) or a positive finite "
                         f"number of seconds")
    plant = jflex.plant_from_config(cfg)
    fits = parse_fits(fit_items, plant, records)
    jflex.check_records(records, len(fits), _slowest_period(plant))
    T = records[0].sample_period
    for r in records[1:]:
        if abs(r.sample_period - T) > 1e-9 * T:
            raise ValueError(f"record '{r.file}' is sampled every {r.sample_period:g} s, record "
                             f"'{records[0].file}' every {T:g} s: records of one fit share a sample period")
    substeps = max(1, math.ceil(T / float(cfg["simulation"]["dt"]) - 1e-9))   # steps of at most simulation.dt
    seg = cut(records, plant.n_links, segment_length(records, segment))
    rest = np.zeros((seg.u.shape[0], 2 * plant.n_dof))
    rest[:, 0] = seg.y[:, 0, seg.outputs.index("x")]
    prob = Problem(jflex.with_terms(plant), tuple(fits), seg, T, substeps, rest, initial == "estimate")
    return prob, fits, parse_noise(noise, seg.outputs)


def identify_plant(cfg: dict, records, fit_items, *, initial: str = "rest", noise=(), segment: float = 0.5,
                   callback=None) -> Identification:
    """Fit ``fit_items`` (``plant.KEY[i][=START]``) to ``records`` (`jflex.Record`) from the
    config's plant: the frequency-domain start, then the output-error fit (`tuning._identify`)."""
    start = time.perf_counter()
    prob, fits, noise_levels = prepare(cfg, records, fit_items, initial=initial, segment=segment, noise=noise)
    theta0 = frequency_start(prob.plant, fits, records, np.log([f.start for f in fits]))
    X0 = initial_states(prob.segments, prob.plant.n_dof, prob.period)
    fit = identify(prob, theta0, X0, noise=noise_levels, callback=callback,
                   slowest_period=_slowest_period(jflex.plant_from_config(cfg)))
    model = [report.simulated(prob, fit, i, r) for i, r in enumerate(records)]
    params = report.parameters(fits, fit)
    cov, corr = report.value_covariance(fit)
    keys = [f.key for f in fits]
    results = {
        "parameters": params, "keys": keys, "covariance": cov.tolist(), "correlation": corr.tolist(),
        "fit_percent": {r.file: {n: report.fit_percent(r.outputs[n], m[n]) for n in m} for r, m in zip(records, model)},
        "noise_std": dict(zip(prob.segments.outputs, fit.sigma.tolist())),
        "modes": report.modes(prob, fit), "iterations": fit.iterations, "converged": fit.converged,
        "cost": fit.cost, "continuity_defect": fit.defect, "initial": initial, "segment_s": segment,
        "substeps": prob.substeps,
        "records": [{"file": r.file, "samples": int(r.time.size), "sample_period": r.sample_period} for r in records],
        "warnings": report.undetermined(params, corr, keys),
        "wall_s": time.perf_counter() - start}
    return Identification(results, config_at(cfg, fits, np.exp(fit.theta)), fit, prob, list(records), fits, model)
