"""The ``[tuning]`` config section: its defaults, plugged into jflex's config schema as `SECTION`
(entry-point group ``jflex.config``), and its validation into a `TuningSpec` (plain values)."""

from __future__ import annotations

from typing import NamedTuple

import jflex
from jflex.schema import Section, choice, integer, number

from ._shaper import merged

DEFAULTS = {
    "steps": 150,            # optimiser steps (--steps overrides)
    "optimizer": "adam",     # adam | sgd
    "learning_rate": 0.05,   # in the log of the weights
    "schedule": "cosine",    # cosine (decay to 10% over the steps) | constant
    "warmup": 0,             # steps of a linear rise of the rate from 0 before the schedule
    "seed": 0,               # robust-batch draw (--seed overrides)
    "case": "two_mode",      # shaping of the tuned loop: unshaped, one_mode, two_mode, three_mode
    # parameters: Q (its diagonal), R, observer (one log-scale of the poles), shaper, integral
    # (lqr.integral), compensation (controller.compensation_gain)
    "tune": ["Q", "R"],
    "t_final": 5.0,          # s, horizon of the tuning rollouts (before/after use simulation.t_final)
    # "grow": a start that does not settle within t_final lengthens the horizon to 1.5 t_s (at
    # most simulation.t_final), said in one line; "fixed": never
    "horizon": "grow",
    "weight_tail": 0.0,      # weight on band_excess, the time-weighted excess over the settling bands
    "u_max": 10.0,           # N, bound on the peak |u|
    "theta_max_deg": 10.0,   # bound on every peak |θ_i|
    "weight_u": 100.0,       # penalty weights on the relative excess over the bounds, squared
    "weight_theta": 100.0,
    "soft_rate": 10.0,       # 1/s, β of the smooth settling time
    "soft_width": 0.1,       # relative width of the smooth settling band edges
    "zero_floor": 1e-9,      # a zero weight starts at this fraction of the largest one
    "robust": {
        "mode": "none",          # none | mean | worst: objective over perturbed plants
        "samples": 16,
        "stiffness_error": 0.2,  # ± fraction, every joint stiffness drawn independently
        "mass_error": 0.2,       # ± fraction, every link mass
        "worst_temperature": 0.05,  # s, soft maximum of the batch (0 = hard max)
        "vertices": False,       # add the 2^(2·links) corners of the error box to the batch
        "distribution": "box",   # box: the ± fractions above | identified: the Gaussian of an identification
        "identified": "",        # with "identified": the jflex identify --json file
        # ± fraction of the cart's Coulomb force, drawn for each plant of either distribution
        # (friction the controller's belief misses); 0 = the distribution's own value
        "coulomb_error": 0.0,
    },
    "shaper": {                  # the input shaper's impulses, when tune holds "shaper"
        "impulses": 7,           # number of impulses, 2 to 32
        "init": "modes",         # modes (ZVD/ZV on the case's lowest modes) | config (the [shaper]) | a jflex shaper JSON file
        "max_duration": None,    # s, bound on the shaper's duration (optional; absent: the tuning horizon)
    },
}
OPTIMIZERS = ("adam", "sgd")
SCHEDULES = ("cosine", "constant")
PARAMETERS = ("Q", "R", "observer", "shaper", "integral", "compensation")
HORIZONS = ("grow", "fixed")
IMPULSES = (2, 32)
ROBUST_MODES = ("none", "mean", "worst")
DISTRIBUTIONS = ("box", "identified")


class RobustSpec(NamedTuple):
    mode: str
    samples: int
    stiffness_error: float
    mass_error: float
    worst_temperature: float
    vertices: bool
    distribution: str = "box"
    identified: object = None      # a jflex.Identified with distribution "identified"
    coulomb_error: float = 0.0
    identified_file: object = ""   # tuning.robust.identified as written (whatever the distribution)


class ShaperSpec(NamedTuple):
    """``max_duration`` resolved: the tuning horizon where ``[tuning.shaper]`` gives none."""

    impulses: int
    init: str
    max_duration: float


class TuningSpec(NamedTuple):
    """Everything `tuning.tune_lqr` needs from ``[tuning]`` (see `DEFAULTS` for meanings)."""

    steps: int
    optimizer: str
    learning_rate: float
    schedule: str
    warmup: int
    seed: int
    case: str
    tune: tuple[str, ...]
    t_final: float
    horizon: str
    weight_tail: float
    u_max: float
    theta_max_deg: float
    weight_u: float
    weight_theta: float
    soft_rate: float
    soft_width: float
    zero_floor: float
    robust: RobustSpec
    shaper: ShaperSpec


def tuning_spec(cfg: jflex.Config | dict, running: bool = True) -> TuningSpec:
    """Validate the config's ``[tuning]``; one-line ``ValueError`` naming the bad key and what is accepted.
    ``running``: the tuning rollouts run (``tune``, a co-design), so what the section asks of the
    rest of the config and of files is checked too: ``tuning.t_final`` a whole number of
    ``simulation.dt``, what ``tuning.tune`` tunes present in ``[lqr]`` and ``[controller]``, the
    plant's corners few enough for ``vertices``, the files of ``tuning.robust.identified`` and
    ``tuning.shaper.init`` read. A command that runs
    none (``reproduce``, ``modes``, ``sweep``, …) checks the section's own values alone."""
    cfg = jflex.as_config(cfg)
    t = cfg.table("tuning")
    r = t["robust"]

    def num(sec, key, what, where="tuning", **bounds):
        return number(sec[key], f"{where}.{key}", "a number" + what, **bounds)

    tune = t["tune"]
    if not isinstance(tune, list) or not tune or any(p not in PARAMETERS for p in tune) or len(set(tune)) != len(tune):
        raise ValueError(f"tuning.tune = {tune!r} is invalid: a non-empty list of distinct names from "
                         f"{', '.join(PARAMETERS)} is accepted")
    if running:
        _check_tunable(tune, cfg)
    t_final = num(t, "t_final", " > 0 (s)", lo=0.0, lo_open=True)
    dt = cfg.simulation.dt
    steps = t_final / dt
    if not steps <= jflex.MAX_STEPS:
        raise ValueError(f"tuning.t_final = {t_final} is {steps:.3g} steps of dt = {dt}: beyond what jflex can run")
    if running and abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise ValueError(f"tuning.t_final = {t_final} is not a whole number of steps of simulation.dt = {dt}: "
                         f"the tuning rollouts run on that grid; choose tuning.t_final as a multiple of dt")
    wr = "tuning.robust"
    for key in ("stiffness_error", "mass_error"):
        if num(r, key, " in [0, 1) (a fraction)", wr, lo=0.0, hi=1.0) >= 1.0:
            raise ValueError(f"tuning.robust.{key} = {r[key]!r} is invalid: expected a number in [0, 1) "
                             f"(an error of 100% makes a stiffness or mass zero)")
    robust = RobustSpec(
        mode=choice(r["mode"], f"{wr}.mode", ROBUST_MODES),
        samples=integer(r["samples"], f"{wr}.samples", 1),
        stiffness_error=float(r["stiffness_error"]), mass_error=float(r["mass_error"]),
        worst_temperature=num(r, "worst_temperature", " ≥ 0 (s)", wr, lo=0.0),
        vertices=_vertices(r["vertices"], cfg, running), **_distribution(r, cfg, running),
        coulomb_error=_coulomb_error(r, cfg), identified_file=r.get("identified"))
    return TuningSpec(
        steps=integer(t["steps"], "tuning.steps", 0),
        optimizer=choice(t["optimizer"], "tuning.optimizer", OPTIMIZERS),
        learning_rate=num(t, "learning_rate", " > 0", lo=0.0, lo_open=True),
        schedule=choice(t["schedule"], "tuning.schedule", SCHEDULES),
        warmup=integer(t["warmup"], "tuning.warmup", 0),
        seed=integer(t["seed"], "tuning.seed", 0),
        case=choice(t["case"], "tuning.case", tuple(jflex.CASES)),
        tune=tuple(tune),
        t_final=t_final,
        horizon=choice(t["horizon"], "tuning.horizon", HORIZONS),
        weight_tail=num(t, "weight_tail", " ≥ 0", lo=0.0),
        u_max=num(t, "u_max", " > 0 (N)", lo=0.0, lo_open=True),
        theta_max_deg=num(t, "theta_max_deg", " > 0 (degrees)", lo=0.0, lo_open=True),
        weight_u=num(t, "weight_u", " ≥ 0", lo=0.0),
        weight_theta=num(t, "weight_theta", " ≥ 0", lo=0.0),
        soft_rate=num(t, "soft_rate", " > 0 (1/s)", lo=0.0, lo_open=True),
        soft_width=num(t, "soft_width", " in (0, 0.5]", lo=0.0, hi=0.5, lo_open=True),
        zero_floor=num(t, "zero_floor", " in (0, 1]", lo=0.0, hi=1.0, lo_open=True),
        robust=robust,
        shaper=_shaper_spec(t, tuple(tune), cfg, running))


def _coulomb_error(r: dict, cfg: jflex.Config) -> float:
    e = number(r["coulomb_error"], "tuning.robust.coulomb_error", "a number in [0, 1) (a fraction)", lo=0.0, hi=1.0)
    if e >= 1.0:
        raise ValueError(f"tuning.robust.coulomb_error = {e!r} is invalid: expected a number in [0, 1) (a fraction)")
    return e


def _check_tunable(tune: list, cfg: jflex.Config) -> None:
    """``integral`` and ``compensation`` tune what the config has: a weight to start from, a
    compensation whose gain to scale."""
    if "integral" in tune and not cfg.lqr.integral:
        raise ValueError("tuning.tune holds \"integral\" but lqr.integral = 0 (no integral action): give its "
                         "starting weight, e.g. lqr.integral = 1e4")
    if "compensation" in tune and cfg.controller.friction_compensation == "none":
        raise ValueError("tuning.tune holds \"compensation\" but controller.friction_compensation = \"none\": "
                         "choose \"estimate\" or \"nominal\"")
    if "compensation" in tune and not cfg.controller.compensation_gain > 0:
        raise ValueError("tuning.tune holds \"compensation\", which tunes the gain's logarithm, but "
                         "controller.compensation_gain = 0: start it above 0")


def _distribution(r: dict, cfg: jflex.Config, running: bool = True) -> dict:
    """``distribution`` and, for ``"identified"``, the distribution read from ``identified`` (only
    its name checked when the tuning does not run)."""
    dist = choice(r["distribution"], "tuning.robust.distribution", DISTRIBUTIONS)
    if dist == "box":
        return {"distribution": dist}
    path = r["identified"]
    if not isinstance(path, str) or not path:
        raise ValueError("tuning.robust.distribution = \"identified\" needs tuning.robust.identified = "
                         "\"FILE.json\" (the JSON of jflex identify --json)")
    if r["vertices"]:
        raise ValueError("tuning.robust.vertices are the corners of the box: they do not go with "
                         "distribution = \"identified\"")
    if not running:
        return {"distribution": dist}
    ident = jflex.identified_distribution(path)
    jflex.check_identified(ident, jflex.plant_from_config(cfg))
    return {"distribution": dist, "identified": ident}


VERTICES_MAX_LINKS = 4   # 2^8 = 256 corner plants


def _vertices(value, cfg: jflex.Config, running: bool = True) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"tuning.robust.vertices = {value!r} is invalid: true or false is accepted")
    if not value or not running:
        return value
    n = jflex.plant_from_config(cfg).n_links    # built only when asked: every validation runs this
    if n > VERTICES_MAX_LINKS:
        raise ValueError(f"tuning.robust.vertices: a {n}-link plant has 2^{2 * n} corners; at most "
                         f"{VERTICES_MAX_LINKS} links are accepted")
    return value


def _start_shaper(init: str, cfg: jflex.Config, where: str, horizon: float) -> jflex.Shaper:
    """The start of a tuned shaper read from the config's ``[shaper]`` or from a shaper file."""
    if init != "config":
        return jflex.shaper_from_file(init, where, horizon, "tuning.t_final")
    shaper = jflex.shaper_from_config(cfg, horizon=False)
    if shaper is None:
        raise ValueError(f"{where}: the config's [shaper] is empty (give its amplitudes and times, or init = \"modes\")")
    if float(max(shaper.times)) >= horizon:
        raise ValueError(f"{where}: the config's [shaper] reaches t = {float(max(shaper.times)):.6g} s, at or beyond "
                         f"tuning.t_final = {horizon:g} s")
    return shaper


def _shaper_spec(t: dict, tune: tuple[str, ...], cfg: jflex.Config, running: bool = True) -> ShaperSpec:
    s, w = t["shaper"], "tuning.shaper"
    impulses = integer(s["impulses"], f"{w}.impulses", IMPULSES[0])
    if impulses > IMPULSES[1]:
        raise ValueError(f"{w}.impulses = {impulses} is invalid: expected an integer in {IMPULSES[0]}…{IMPULSES[1]}")
    init = s["init"]
    if not isinstance(init, str) or not (init in ("modes", "config") or init.endswith(".json")):
        raise ValueError(f"{w}.init = {init!r} is invalid: \"modes\", \"config\" or the path of a jflex shaper .json file "
                         f"is accepted")
    if "shaper" in tune and t["case"] == "unshaped":
        raise ValueError("tuning.case = 'unshaped' is full-state feedback, but a tuned shaper runs with the "
                         "observer, as every shaped case: choose one_mode, two_mode or three_mode")
    bound = (float(t["t_final"]) if s["max_duration"] is None else
             number(s["max_duration"], f"{w}.max_duration", "a number > 0 (s)", lo=0.0, lo_open=True))
    if running and "shaper" in tune and init != "modes":    # read the file now, before anything is computed
        # an impulse at or beyond the tuning horizon never acts in the objective's rollouts
        A, times = merged(_start_shaper(init, cfg, f"{w}.init = '{init}'", float(t["t_final"])))
        if A.size > impulses:
            raise ValueError(f"{w}.impulses = {impulses} is fewer than the {A.size} impulses of {w}.init = '{init}'")
        if times[-1] >= bound:
            raise ValueError(f"{w}.max_duration = {bound} s is not longer than {w}.init = '{init}' "
                             f"({times[-1]:.6g} s)")
    return ShaperSpec(impulses, init, bound)


SECTION = Section("tuning", DEFAULTS, lambda cfg: tuning_spec(cfg, running=False))
"""``[tuning]`` in jflex's config schema (registered under the entry-point group ``jflex.config``)."""
