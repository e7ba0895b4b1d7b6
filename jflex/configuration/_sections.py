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


def _frozen(v):
    """A TOML value made immutable: lists as tuples, tables as read-only mappings."""
    if isinstance(v, list):
        return tuple(_frozen(x) for x in v)
    if isinstance(v, dict):
        return MappingProxyType({k: _frozen(x) for k, x in v.items()})
    return v


def section_record(cls, table: Mapping):
    """``cls`` (a frozen dataclass of one section) from the section's table; a key the table
    lacks takes the field's default (a hand-made dict with part of a section)."""
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: _frozen(v) for k, v in table.items() if k in names})


@dataclasses.dataclass(frozen=True)
class PlantSection:
    """``[plant]`` as written (SI units); `jflex.plant_from_config` makes the `jflex.Plant`."""

    cart_mass: float = 1.0
    link_masses: tuple = ()
    link_lengths: tuple = ()
    joint_stiffness: tuple = ()
    gravity: float = 9.8
    joint_damping: tuple = ()
    cart_friction: float = 0.0
    cart_coulomb: float = 0.0
    coulomb_velocity: float = 0.01
    cart_stiction: float = 0.0
    stribeck_velocity: float = 0.02
    beam: Mapping | None = None       # [plant.beam], when the pole is a beam


@dataclasses.dataclass(frozen=True)
class LqrSection:
    """``[lqr]``: ``Q`` (a diagonal, a matrix or "auto"), ``R``, the integral's weight and band."""

    Q: Any = "auto"
    R: Any = 1.0
    integral: float = 0.0
    integral_band: float = 0.0


@dataclasses.dataclass(frozen=True)
class ObserverSection:
    """``[observer]``: the reduced-order observer's poles as written (or "auto")."""

    poles: Any = "auto"


@dataclasses.dataclass(frozen=True)
class SimulationSection:
    """``[simulation]``: horizon and step (s), the move (m), the real world's options."""

    t_final: float = 10.0
    dt: float = 0.001
    move: float = 1.0
    saturation: float = 0.0
    noise_std: float = 0.0
    noise_seed: int = 0
    initial_angles: tuple = ()
    settle_x_tol: float = 0.01
    settle_theta_tol_deg: float = 0.25
    bound: float = 1e3


@dataclasses.dataclass(frozen=True)
class ShaperSection:
    """``[shaper]``: the tuned case's impulses (empty: none)."""

    amplitudes: tuple = ()
    times: tuple = ()


@dataclasses.dataclass(frozen=True)
class SensorsSection:
    """``[sensors]``: what an experiment records beside the cart position."""

    theta_noise: float = 0.0


@dataclasses.dataclass(frozen=True)
class ControllerSection:
    """``[controller]``: the digital controller and the friction compensation."""

    sample_period: float = 0.0
    delay: float = 0.0
    encoder_resolution: float = 0.0
    design: str = "emulation"
    friction_compensation: str = "none"
    compensation_gain: float = 1.0
    viscous: float | None = None
    coulomb: float | None = None
    coulomb_velocity: float | None = None


OWN = {"plant": PlantSection, "lqr": LqrSection, "observer": ObserverSection, "simulation": SimulationSection,
       "shaper": ShaperSection, "sensors": SensorsSection, "controller": ControllerSection}


class Config(Mapping):
    """A resolved config: typed sections as attributes (``config.simulation.t_final``), a
    plugged-in section's table by `table`, the raw dict by `to_dict`. Immutable:
    `jflex.config_with` gives a changed copy, validated again."""

    __slots__ = ("_raw", "_sections")

    def __init__(self, raw: Mapping):
        self._raw = copy.deepcopy(dict(raw))
        self._sections = {name: section_record(cls, self._raw.get(name, {})) for name, cls in OWN.items()}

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
