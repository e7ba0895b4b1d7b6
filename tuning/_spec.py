"""The ``[tuning]`` config section, validated into a `TuningSpec` (plain Python values)."""

from __future__ import annotations

from typing import NamedTuple

CASES = ("unshaped", "one_mode", "two_mode", "three_mode")
OPTIMIZERS = ("adam", "sgd")
SCHEDULES = ("cosine", "constant")
PARAMETERS = ("Q", "R", "observer")
ROBUST_MODES = ("none", "mean", "worst")


class RobustSpec(NamedTuple):
    mode: str
    samples: int
    stiffness_error: float
    mass_error: float
    worst_temperature: float


class TuningSpec(NamedTuple):
    """Everything `tuning.tune_lqr` needs from ``[tuning]`` (see `jflex.DEFAULTS` for meanings)."""

    steps: int
    optimizer: str
    learning_rate: float
    schedule: str
    seed: int
    case: str
    tune: tuple[str, ...]
    t_final: float
    u_max: float
    theta_max_deg: float
    weight_u: float
    weight_theta: float
    soft_rate: float
    soft_width: float
    zero_floor: float
    robust: RobustSpec


def _num(sec: dict, key: str, where: str, lo=None, hi=None, lo_open=False, what="") -> float:
    v = sec[key]
    name = f"{where}.{key}"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{name} = {v!r} is invalid: expected a number{what}")
    v = float(v)
    if v != v or (lo is not None and (v < lo or (lo_open and v == lo))) or (hi is not None and v > hi):
        raise ValueError(f"{name} = {v!r} is invalid: expected a number{what}")
    return v


def _int(sec: dict, key: str, where: str, lo: int) -> int:
    v = sec[key]
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ValueError(f"{where}.{key} = {v!r} is invalid: expected an integer ≥ {lo}")
    return v


def _choice(sec: dict, key: str, where: str, options) -> str:
    v = sec[key]
    if v not in options:
        raise ValueError(f"{where}.{key} = {v!r} is invalid: one of {', '.join(options)} is accepted")
    return v


def tuning_spec(cfg: dict) -> TuningSpec:
    """Validate ``cfg["tuning"]``; one-line ``ValueError`` naming the bad key and what is accepted."""
    t = cfg["tuning"]
    w = "tuning"
    tune = t["tune"]
    if not isinstance(tune, list) or not tune or any(p not in PARAMETERS for p in tune) or len(set(tune)) != len(tune):
        raise ValueError(f"tuning.tune = {tune!r} is invalid: a non-empty list of distinct names from "
                         f"{', '.join(PARAMETERS)} is accepted")
    t_final = _num(t, "t_final", w, 0.0, lo_open=True, what=" > 0 (s)")
    dt = cfg["simulation"]["dt"]
    steps = t_final / dt
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise ValueError(f"tuning.t_final = {t_final} is not a whole number of steps dt = {dt}")
    r = t["robust"]
    wr = "tuning.robust"
    robust = RobustSpec(
        mode=_choice(r, "mode", wr, ROBUST_MODES),
        samples=_int(r, "samples", wr, 1),
        stiffness_error=_num(r, "stiffness_error", wr, 0.0, 1.0, what=" in [0, 1) (a fraction)"),
        mass_error=_num(r, "mass_error", wr, 0.0, 1.0, what=" in [0, 1) (a fraction)"),
        worst_temperature=_num(r, "worst_temperature", wr, 0.0, what=" ≥ 0 (s)"))
    for key in ("stiffness_error", "mass_error"):
        if getattr(robust, key) >= 1.0:
            raise ValueError(f"tuning.robust.{key} = {r[key]!r} is invalid: expected a number in [0, 1) "
                             f"(an error of 100% makes a stiffness or mass zero)")
    return TuningSpec(
        steps=_int(t, "steps", w, 0),
        optimizer=_choice(t, "optimizer", w, OPTIMIZERS),
        learning_rate=_num(t, "learning_rate", w, 0.0, lo_open=True, what=" > 0"),
        schedule=_choice(t, "schedule", w, SCHEDULES),
        seed=_int(t, "seed", w, 0),
        case=_choice(t, "case", w, CASES),
        tune=tuple(tune),
        t_final=t_final,
        u_max=_num(t, "u_max", w, 0.0, lo_open=True, what=" > 0 (N)"),
        theta_max_deg=_num(t, "theta_max_deg", w, 0.0, lo_open=True, what=" > 0 (degrees)"),
        weight_u=_num(t, "weight_u", w, 0.0, what=" ≥ 0"),
        weight_theta=_num(t, "weight_theta", w, 0.0, what=" ≥ 0"),
        soft_rate=_num(t, "soft_rate", w, 0.0, lo_open=True, what=" > 0 (1/s)"),
        soft_width=_num(t, "soft_width", w, 0.0, 0.5, lo_open=True, what=" in (0, 0.5]"),
        zero_floor=_num(t, "zero_floor", w, 0.0, 1.0, lo_open=True, what=" in (0, 1]"),
        robust=robust)
