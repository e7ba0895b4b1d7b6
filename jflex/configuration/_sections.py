"""A resolved config, parsed once: `Config`.

`resolve_config` validates the raw dict (the TOML file and ``--set`` merged onto the defaults)
and hands the code below a `Config`: jflex's own sections as frozen, typed records (`PlantSection`,
`LqrSection`, `ObserverSection`, `SimulationSection`, `ShaperSection`, `SensorsSection`,
`ControllerSection`; lists as tuples); a plugged-in section's own code gets its table by
``config.table("tuning")`` and parses it into its own record. The raw dict stays inside
(`Config.to_dict` gives a copy): it is what TOML, JSON and fingerprints are written from. A
`Config` reads like the dict it came from (``config["lqr"]`` is a copy of that table), so a
notebook that indexed the dict still runs; jflex's own code reads the typed sections.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any


PAPER_OBSERVER_POLES = ["-20", "-22+60j", "-22-60j", "-60+69j", "-60-69j"]

# the defaults of jflex's own sections (TOML values): the one table that `config_defaults`,
# `resolve_config` and the typed records below read
DEFAULTS: dict = {
    "plant": {
        "cart_mass": 1.0,
        "link_masses": [0.05, 0.05],
        "link_lengths": [1.0, 1.0],
        "joint_stiffness": [5.0, 500.0],
        "gravity": 9.8,
        "joint_damping": [],       # N·m·s/rad, one per joint; [] = none
        "cart_friction": 0.0,      # N·s/m, viscous
        "cart_coulomb": 0.0,       # N, Coulomb friction (nonlinear plant only)
        "coulomb_velocity": 0.01,  # m/s, the Coulomb law's smoothing: F_c·tanh(ẋ / v_s)
        "cart_stiction": 0.0,      # N, breakaway force of the Stribeck term (≥ cart_coulomb); 0 = none
        "stribeck_velocity": 0.02,  # m/s, the Stribeck velocity v_st: F_c + (F_s − F_c)·exp(−(ẋ/v_st)²)
    },
    # integral: the weight W on ξ = ∫ (x − r) dt (the LQR on the plant augmented by ξ); 0 = none
    # integral_band (m): ξ̇ = e·exp(−(e/band)²), the integration fading out beyond it; 0 = ξ̇ = e
    "lqr": {"Q": [5000.0, 500.0, 0.0, 20.0, 0.0, 0.0], "R": 50.0, "integral": 0.0, "integral_band": 0.0},
    "observer": {"poles": list(PAPER_OBSERVER_POLES)},
    "simulation": {
        "t_final": 10.0,       # s
        "dt": 0.001,           # s, integrator step (the stiff part is integrated exactly)
        "move": 1.0,           # m, cart set point of the step
        "saturation": 0.0,     # N, actuator limit |u| ≤ saturation; 0 = none
        "noise_std": 0.0,      # m, white noise on the measured cart position (per step)
        "noise_seed": 0,
        "initial_angles": [],  # rad, initial pole disturbance θ(0) (relative angles); [] = rest
        "settle_x_tol": 0.01,  # m, settling band of the cart
        "settle_theta_tol_deg": 0.25,
        "bound": 1e3,          # a state beyond this (m, rad, m/s, rad/s) counts as diverged
    },
    # the shaper of case "tuned" (jflex tune --write-config writes it); empty = none
    "shaper": {"amplitudes": [], "times": []},
    # what an identification experiment records beside x (jflex excite); x's noise and rounding
    # are simulation.noise_std and controller.encoder_resolution
    "sensors": {"theta_noise": 0.0},   # rad, white noise on each recorded angle
    # the digital controller (jflex.synthesis._sampling); sample_period = 0: the continuous one
    "controller": {
        "sample_period": 0.0,       # s
        "delay": 0.0,               # s, from a sample to its force (0 … sample_period)
        "encoder_resolution": 0.0,  # m, quantum of the measured cart position; 0 = none
        # "emulation": the continuous design run at the rate; "discrete": designed for it
        # (dlqr on the sampled plant with the delay, a sampled observer; jflex.synthesis._discrete_design)
        "design": "emulation",
        # friction compensation u_c = g·(ĉ_v·v + F̂_c·tanh(v / v̂_s)) (jflex.simulation._compensation):
        # "none", "estimate" (v the estimated cart velocity) or "nominal" (the design model's)
        "friction_compensation": "none",
        "compensation_gain": 1.0,   # g
        # the controller's belief of the friction; unset: the plant's value at design time
        "viscous": None,            # ĉ_v, N·s/m
        "coulomb": None,            # F̂_c, N
        "coulomb_velocity": None,   # v̂_s, m/s
    },
}


def _frozen(v):
    """A TOML value made immutable: lists as tuples, tables as read-only mappings."""
    if isinstance(v, list):
        return tuple(_frozen(x) for x in v)
    if isinstance(v, dict):
        return MappingProxyType({k: _frozen(x) for k, x in v.items()})
    return v


def section_record(name: str, table: Mapping):
    """Section ``name``'s frozen record from its table; a key the table lacks (a hand-made dict
    with part of a section) takes its value from `DEFAULTS`."""
    cls = OWN[name]
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: _frozen(v) for k, v in {**DEFAULTS[name], **table}.items() if k in names})


@dataclasses.dataclass(frozen=True)
class PlantSection:
    """``[plant]`` as written (SI units); `jflex.plant_from_config` makes the `jflex.Plant`."""

    cart_mass: float
    link_masses: tuple
    link_lengths: tuple
    joint_stiffness: tuple
    gravity: float
    joint_damping: tuple
    cart_friction: float
    cart_coulomb: float
    coulomb_velocity: float
    cart_stiction: float
    stribeck_velocity: float
    beam: Mapping | None = None       # [plant.beam], when the pole is a beam (not in DEFAULTS)


@dataclasses.dataclass(frozen=True)
class LqrSection:
    """``[lqr]``: ``Q`` (a diagonal, a matrix or "auto"), ``R``, the integral's weight and band."""

    Q: Any
    R: Any
    integral: float
    integral_band: float


@dataclasses.dataclass(frozen=True)
class ObserverSection:
    """``[observer]``: the reduced-order observer's poles as written (or "auto")."""

    poles: Any


@dataclasses.dataclass(frozen=True)
class SimulationSection:
    """``[simulation]``: horizon and step (s), the move (m), the real world's options."""

    t_final: float
    dt: float
    move: float
    saturation: float
    noise_std: float
    noise_seed: int
    initial_angles: tuple
    settle_x_tol: float
    settle_theta_tol_deg: float
    bound: float


@dataclasses.dataclass(frozen=True)
class ShaperSection:
    """``[shaper]``: the tuned case's impulses (empty: none)."""

    amplitudes: tuple
    times: tuple


@dataclasses.dataclass(frozen=True)
class SensorsSection:
    """``[sensors]``: what an experiment records beside the cart position."""

    theta_noise: float


@dataclasses.dataclass(frozen=True)
class ControllerSection:
    """``[controller]``: the digital controller and the friction compensation."""

    sample_period: float
    delay: float
    encoder_resolution: float
    design: str
    friction_compensation: str
    compensation_gain: float
    viscous: float | None
    coulomb: float | None
    coulomb_velocity: float | None


OWN = {"plant": PlantSection, "lqr": LqrSection, "observer": ObserverSection, "simulation": SimulationSection,
       "shaper": ShaperSection, "sensors": SensorsSection, "controller": ControllerSection}


class Config(Mapping):
    """A resolved config: typed sections as attributes (``config.simulation.t_final``), a
    plugged-in section's table by `table`, the raw dict by `to_dict`. Immutable:
    `jflex.config_with` gives a changed copy, validated again."""

    __slots__ = ("_raw", "_sections")

    def __init__(self, raw: Mapping):
        self._raw = copy.deepcopy(dict(raw))
        self._sections = {name: section_record(name, self._raw.get(name, {})) for name in OWN}

    def __getattr__(self, name):
        sections = object.__getattribute__(self, "_sections")
        if name in sections:
            return sections[name]
        raise AttributeError(f"a Config has no section '{name}' (its own: {', '.join(OWN)}; others by .table(name))")

    def table(self, name: str) -> dict:
        """A copy of section ``name``'s table as resolved (plain TOML values): a plugged-in
        section's own code parses it."""
        return copy.deepcopy(self._raw[name])

    def to_dict(self) -> dict:
        """A copy of the resolved dict (for TOML, JSON and fingerprints)."""
        return copy.deepcopy(self._raw)

    def __getitem__(self, key):
        return copy.deepcopy(self._raw[key])

    def __iter__(self):
        return iter(self._raw)

    def __len__(self):
        return len(self._raw)

    def __repr__(self):
        return f"Config({', '.join(self._raw)})"

    def __copy__(self):
        return self                     # immutable: a copy is itself

    def __deepcopy__(self, memo):
        return self

    def __reduce__(self):               # (pickled for a worker process: rebuilt from its dict)
        return Config, (self._raw,)

    def __setattr__(self, name, value):
        if name in Config.__slots__ and not hasattr(self, name):
            object.__setattr__(self, name, value)
            return
        raise AttributeError("a Config is immutable: jflex.config_with(config, changes) gives a changed copy")


def plain(v):
    """A section's value as TOML wrote it: tuples as lists, read-only tables as dicts."""
    if isinstance(v, tuple):
        return [plain(x) for x in v]
    if isinstance(v, Mapping):
        return {k: plain(x) for k, x in v.items()}
    return v


def raw_of(cfg) -> dict:
    """The raw dict behind a `Config` (not a copy: the configuration package reads it), or ``cfg``."""
    return cfg._raw if isinstance(cfg, Config) else cfg


def as_config(cfg) -> Config:
    """``cfg`` as a `Config`: itself when it is one, else the dict parsed (not validated)."""
    return cfg if isinstance(cfg, Config) else Config(cfg)
