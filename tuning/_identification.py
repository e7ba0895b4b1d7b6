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
from ._cart_only import held_modes, staged_start
from ._output_error import FLOOR_STEP_IN_STD, STEP_IN_STD, Fit, Problem, chain, identify
from ._residuals import LAGS, correlations, share_outside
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


def failure(fit: Fit, whiteness: dict, noise: dict, model: list, records) -> str | None:
    """Why the fit is not at the minimum of a model that explains its data, in one line (None
    when it is): the outputs whose residuals are not white or (a given noise level) over 1.5×
    that level, and steps still a share of the std (unless every output is fitted to rounding
    level, where the std is the rounding's too)."""
    why = []
    for r, m in zip(records, model):
        colored = {n: c.auto_outside for n, c in whiteness[r.file].items() if not c.white}
        if colored:
            why.append(f"the model does not explain {', '.join(colored)} in '{r.file}' "
                       f"({', '.join(map(str, colored.values()))} of {LAGS} autocorrelation lags of the residuals "
                       f"outside the 99 % band of white noise)")
        ratio = {n: float(np.sqrt(np.mean((r.outputs[n] - m[n]) ** 2))) / noise[n] for n in m
                 if n in noise and n not in colored}
        loud = {n: v for n, v in ratio.items() if v > 1.5}
        if loud:
            why.append(f"the model does not explain {', '.join(loud)} in '{r.file}' (the residuals' rms "
                       f"{', '.join(f'{v:.3g}' for v in loud.values())}× the given noise)")
    exact = all(c.exact for outs in whiteness.values() for c in outs.values())
    if not fit.converged and not exact:     # (an exact record's stds are the rounding's: no test)
        why.append(f"the fit is not at its minimum (its last Gauss–Newton step moves a value by "
                   f"{fit.gap.step_std:.3g} of its std; converged: < {STEP_IN_STD:g}, or < {FLOOR_STEP_IN_STD:g} "
                   f"where no step lowers the cost)")
    return "; ".join(why) or None


def _check_finite(value, where: str = "") -> None:
    """Every number of the results finite: non-finite arithmetic is an error, never a NaN in a
    report (None stands only for what is not determined)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}" if where else str(k))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_finite(v, f"{where}[{i}]")
    elif isinstance(value, float) and not np.isfinite(value):
        raise ValueError(f"the fit's arithmetic was not finite ({where} = {value}): check the records for values "
                         f"no rig records, or start nearer with --fit KEY=START")


def _slowest_period(plant) -> float:
    wn = jflex.oscillatory_modes(np.asarray(jflex.linearize(plant).A))[0]
    return float(2 * np.pi / wn[0]) if wn.size else 0.0


def prepare(cfg: jflex.Config | dict, records, fit_items, *, initial: str, segment: float, noise=()) -> tuple[Problem, list[FitKey], dict]:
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
    substeps = jflex.hold_substeps(T, jflex.as_config(cfg).simulation.dt)
    seg = cut(records, plant.n_links, segment_length(records, segment))
    rest = np.zeros((seg.u.shape[0], 2 * plant.n_dof))
    rest[:, 0] = seg.y[:, 0, seg.outputs.index("x")]
    with np.errstate(divide="ignore"):
        bounds = np.log([[f.low, f.high] for f in fits])
    prob = Problem(jflex.with_terms(plant), tuple(fits), seg, T, substeps, rest, initial == "estimate", bounds)
    return prob, fits, parse_noise(noise, seg.outputs)


def _start(prob, fits, records, X0) -> np.ndarray:
    """The fit's start: the frequency-domain start (`frequency_start`), kept only where its
    outputs are nearer the records than the given start's (each record run through its segments
    from its start, `chained`): the peaks of a record whose force has power on a few lines only
    (a designed experiment) or of an output a mode barely moves can be the noise's, not the
    plant's."""
    given = np.log([f.start for f in fits])
    moved = np.clip(frequency_start(prob.plant, fits, records, given), prob.bounds[:, 0], prob.bounds[:, 1])
    if np.array_equal(moved, given):
        return moved
    seg = prob.segments
    scale = np.sqrt(np.sum((seg.mask * seg.y) ** 2, axis=(0, 1)) / np.sum(seg.mask, axis=(0, 1)))

    def misfit(theta):
        return float(np.sum((seg.mask * (seg.y - chained(prob, theta, X0)) / np.maximum(scale, 1e-300)) ** 2))

    return moved if misfit(moved) <= misfit(given) else given


def chained(prob: Problem, theta, X0) -> np.ndarray:
    """The model's outputs (S, L, ny) with each record run through its segments in turn: its
    first segment from its data-based state ``X0``, at rest where the fit holds it there, each
    later one from the end of the one before, as the fit's continuity makes them. (Each segment
    from its own data-based state instead, a velocity differenced from a noisy position drifts the
    cart by millimetres over a segment: a comparison of two starts would then read that drift.)"""
    return chain(prob, theta, X0)[1]


def identify_plant(cfg: jflex.Config | dict, records, fit_items, *, initial: str = "rest", noise=(), segment: float = 0.5,
                   callback=None) -> Identification:
    """Fit ``fit_items`` (``plant.KEY[i][=START]``) to ``records`` (`jflex.Record`) from the
    config's plant: the frequency-domain start, then the output-error fit (`tuning._output_error`)."""
    start = time.perf_counter()
    prob, fits, noise_levels = prepare(cfg, records, fit_items, initial=initial, segment=segment, noise=noise)
    X0 = initial_states(prob.segments, prob.plant.n_dof, prob.period)
    theta0 = _start(prob, fits, records, X0)
    slowest, spent = _slowest_period(jflex.plant_from_config(cfg)), 0
    if held_modes(prob):                   # the cart's position alone: the higher modes scanned first
        theta0, X0, spent = staged_start(prob, theta0, X0, noise=noise_levels, slowest_period=slowest,
                                         callback=callback)
        slowest = 0.0                      # that start is the whole records': no continuation
    fit = identify(prob, theta0, X0, noise=noise_levels, callback=callback, slowest_period=slowest)
    fit = fit._replace(iterations=fit.iterations + spent)
    model = [report.simulated(prob, fit, i, r) for i, r in enumerate(records)]
    whiteness = {r.file: {n: correlations(r.outputs[n] - m[n], r.u, r.outputs[n]) for n in m} for r, m in zip(records, model)}
    why = failure(fit, whiteness, noise_levels, model, records)
    params = report.parameters(fits, fit)
    cov, corr = report.value_covariance(fit)
    keys = [f.key for f in fits]
    results = {
        "parameters": params, "keys": keys, "covariance": cov, "correlation": corr,
        "fit_percent": {r.file: {n: report.fit_percent(r.outputs[n], m[n]) for n in m} for r, m in zip(records, model)},
        "noise_std": dict(zip(prob.segments.outputs, fit.sigma.tolist())),
        "modes": report.modes(prob, fit), "iterations": fit.iterations,
        "converged": why is None, "failure": why,
        "at_minimum": fit.converged, "gap": {"step_std": fit.gap.step_std, "chi2": fit.gap.chi2},
        "whiteness": {f: {n: dict(zip(("autocorrelation_outside", "cross_correlation_outside"), share_outside(c)))
                          for n, c in outs.items()} for f, outs in whiteness.items()},
        "cost": fit.cost, "continuity_defect": fit.defect, "initial": initial, "segment_s": segment,
        "substeps": prob.substeps,
        "records": [{"file": r.file, "samples": int(r.time.size), "sample_period": r.sample_period} for r in records],
        "warnings": report.undetermined(params, corr, keys, fits, fit),
        "wall_s": time.perf_counter() - start}
    _check_finite(results)
    return Identification(results, config_at(cfg, fits, np.exp(fit.theta)), fit, prob, list(records), fits, model)
